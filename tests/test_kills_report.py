"""The README report's saturation column (dev/report/__init__.py) on known metrics."""
from dev import report


def test_saturation_text():
    assert report._saturation({"saturated_fraction": 0.0}) == "none"
    assert report._saturation({"saturated_fraction": 1.0, "saturation_end_s": 5.0}) == "100 %"
    assert report._saturation({"saturated_fraction": 0.25, "saturation_end_s": 0.4}) == "25.0 %, until 0.40 s"
