; IEEE-754 binary32 add, subtract, multiply, divide and square root, round to nearest even,
; results that are tiny flushed to a zero of their sign (as an x86 SSE unit computes with
; MXCSR.FTZ set, the host build's mode: tininess after rounding, exact tiny results flushed too;
; subnormal operands are exact, no DAZ): symquad's replacement of avr-libc's __addsf3, __subsf3,
; __mulsf3, __divsf3 and sqrt (sqrtf, below), with every shift by whole bytes (a move) and at
; most 7 single bits (steps of 4, 2 and 1), so that the worst case lies close to the typical
; one.  No result is subnormal.
; avr-gcc ABI: a in r25:r22, b in r21:r18, the result in r25:r22; r18-r27, r30, r31, r0 and T
; are clobbered, r1 (zero) is kept (restored to zero after the hardware multiplies).
; Registers of the adder: r26 the result's exponent, r27 the exponent difference, r30 the guard
; byte, r31 sticky (nonzero: bits lost below the guard byte), T the result's sign, r0 bit 7: the
; operation is an effective subtraction; the multiplier's general path and the divider end in
; the adder's rounding with the same registers (the multiplier's fast path, both operands normal
; and the product's exponent in range, rounds inline).  NaN results are 0xffc00000.
; Repeated shift sequences are assembler macros (FA_SHR, FA_SHL; FM_PRODUCT the 24x24-bit
; product; FD_BIT, FD_BITS the divider's unrolled steps).
; FA_SHR n: b r20:r19:r18 and the guard byte r30 right by n bits (FA_SHL n: the sum r24:r23:
; r22 and the guard byte left by n bits)

.macro FA_SHR n
	.rept \n
	lsr r20
	ror r19
	ror r18
	ror r30
	.endr
.endm
.macro FA_SHL n
	.rept \n
	lsl r30
	rol r22
	rol r23
	rol r24
	.endr
.endm
	.section .text.symquad_fplib,"ax",@progbits
	.global __subsf3
	.type __subsf3, @function
	.global __addsf3
	.type __addsf3, @function
__subsf3:
	subi r21, 0x80
__addsf3:
	; order the operands: |a| >= |b|
	mov r26, r25
	andi r26, 0x7f
	mov r27, r21
	andi r27, 0x7f
	cp r22, r18
	cpc r23, r19
	cpc r24, r20
	cpc r26, r27
	brsh 1f
	movw r30, r22
	movw r22, r18
	movw r18, r30
	movw r30, r24
	movw r24, r20
	movw r20, r30
1:	bst r25, 7
	mov r0, r25
	eor r0, r21
	; biased exponents: ea r27, eb r31
	movw r26, r24
	lsl r26
	rol r27
	movw r30, r20
	lsl r30
	rol r31
	cpi r27, 0xff
	breq .Lfa_sp
	tst r27
	breq .Lfa_ti
	tst r31
	breq 4f
	ori r20, 0x80
5:	ori r24, 0x80
	; r26 = ea, the exponent difference d = ea - eb, 0..253
	mov r26, r27
	sub r27, r31
	clr r30
	clr r31
	cpi r27, 26
	brlo 6f
	; d >= 26: b is below a quarter of a's last place, below the guard byte's top two bits
	; even after a one-bit normalisation, so it rounds as any nonzero bits there (sticky)
	clr r18
	clr r19
	clr r20
	ldi r31, 1
	rjmp .Lfa_aligned
4:	; b zero or subnormal
	mov r30, r18
	or r30, r19
	or r30, r20
	brne 41f
	ret			; b is zero: a (unchanged bits) is the sum
41:	ldi r31, 1
	rjmp 5b
.Lfa_sp:
	mov r27, r31		; eb
	rjmp .Lfa_special
.Lfa_ti:
	rjmp .Lfa_tiny
6:	; b >>= d mod 8 into the guard byte (nothing lost: 4 bits, by nibble swaps while the
	; guard is empty, then 2 and 1), then by whole bytes into the guard and sticky
	sbrs r27, 2
	rjmp 7f
	swap r18
	mov r30, r18
	andi r30, 0xf0
	swap r19
	eor r18, r19
	andi r18, 0x0f
	eor r18, r19
	swap r20
	eor r19, r20
	andi r19, 0x0f
	eor r19, r20
	andi r20, 0x0f
7:	sbrs r27, 1
	rjmp 8f
	FA_SHR 2
8:	sbrs r27, 0
	rjmp 9f
	FA_SHR 1
9:	cpi r27, 8
	brlo .Lfa_aligned
	mov r31, r30
	mov r30, r18
	mov r18, r19
	mov r19, r20
	clr r20
	cpi r27, 16
	brlo .Lfa_aligned
	or r31, r30
	mov r30, r18
	mov r18, r19
	clr r19
	cpi r27, 24
	brlo .Lfa_aligned
	or r31, r30
	mov r30, r18
	clr r18
.Lfa_aligned:
	sbrs r0, 7
	rjmp .Lfa_add
	; effective subtraction: a.0 - b.guard, less one where bits of b were lost (the true
	; difference lies above by a fraction of the guard byte's unit: sticky stays set)
	clr r27
	cp r1, r31
	sbc r27, r30
	sbc r22, r18
	sbc r23, r19
	sbc r24, r20
	mov r30, r27
	brpl 19f
	rjmp .Lfa_round
19:	; normalise: whole bytes while the top byte is zero and the exponent allows (zero
	; tested only where the top byte is), then bits
	tst r24
	brne 12f
	mov r27, r23
	or r27, r22
	or r27, r30
	or r27, r31
	brne 11f
	rjmp .Lfa_zero
11:	cpi r26, 9
	brlo 12f
	mov r24, r23
	mov r23, r22
	mov r22, r30
	clr r30
	subi r26, 8
	tst r24
	breq 11b
12:	; then at most 7 bits (the leading zeros of the top byte, or the exponent less one where
	; that is fewer: a subnormal result): 4, 2 and 1 where each fits
	mov r27, r24
	andi r27, 0xf0
	brne 17f
	cpi r26, 5
	brlo 17f
	swap r24		; left by 4 (r24 < 16): nibble swaps
	swap r23
	eor r24, r23
	andi r24, 0xf0
	eor r24, r23
	swap r22
	eor r23, r22
	andi r23, 0xf0
	eor r23, r22
	swap r30
	eor r22, r30
	andi r22, 0xf0
	eor r22, r30
	andi r30, 0xf0
	subi r26, 4
17:	mov r27, r24
	andi r27, 0xc0
	brne 18f
	cpi r26, 3
	brlo 18f
	FA_SHL 2
	subi r26, 2
18:	sbrc r24, 7
	rjmp .Lfa_round
	cpi r26, 2
	brlo .Lfa_round		; exponent 1 and no leading one: a subnormal result
	FA_SHL 1
	dec r26
.Lfa_round:
	; round to nearest, ties to even: guard bit 7 is the half, the rest and sticky above it
	sbrs r30, 7
	rjmp .Lfa_pack
	andi r30, 0x7f
	or r30, r31
	brne 13f
	sbrs r22, 0
	rjmp .Lfa_pack
13:	sec
	adc r22, r1
	adc r23, r1
	adc r24, r1
	brcc .Lfa_pack
	ror r24			; 0x800000: the significand carried into the next binade
	inc r26
	cpi r26, 0xff
	breq .Lfa_inf
.Lfa_pack:
	sbrs r24, 7
	rjmp .Lfa_flush		; no leading one (exponent 1): a tiny sum (exact), flushed
	lsl r24
	lsr r26
	ror r24
	mov r25, r26
	bld r25, 7
	ret
.Lfa_add:
	; effective addition: a's guard byte is zero
	add r22, r18
	adc r23, r19
	adc r24, r20
	brcc .Lfa_round
	ror r24
	ror r23
	ror r22
	ror r30
	brcc 10f
	ori r31, 1
10:	inc r26
	cpi r26, 0xff
	brne .Lfa_round
.Lfa_inf:
	ldi r25, 0x7f
	ldi r24, 0x80
	clr r23
	clr r22
	bld r25, 7
	ret
.Lfa_zero:
	; exact cancellation: +0
	clr r25
	clr r24
	clr r23
	clr r22
	ret
.Lfa_tiny:
	; a (and so b) zero or subnormal: a sum of like signs is the magnitudes' bit patterns added
	; (a carry into the exponent field is the normal result), else tiny: a zero of the sign T;
	; a difference is tiny or zero: +0 where |a| = |b|, else a zero of the sign T
	sbrc r0, 7
	rjmp 14f
	add r22, r18
	adc r23, r19
	adc r24, r20
	sbrs r24, 7
	rjmp .Lfa_flush
	clr r25
	bld r25, 7
	ret
14:	cp r22, r18
	cpc r23, r19
	cpc r24, r20
	brne .Lfa_flush
	rjmp .Lfa_zero
.Lfa_flush:
	; a tiny result: the zero of the result's sign T
	clr r25
	clr r24
	clr r23
	clr r22
	bld r25, 7
	ret
.Lfa_special:
	; a is infinite or NaN (|a| >= |b|)
	mov r30, r24
	andi r30, 0x7f
	or r30, r23
	or r30, r22
	brne .Lfa_nan
	cpi r27, 0xff
	brne 16f
	sbrc r0, 7
	rjmp .Lfa_nan		; inf - inf
16:	ret
.Lfa_nan:
	ldi r25, 0xff
	ldi r24, 0xc0
	clr r23
	clr r22
	ret
	.size __addsf3, . - __addsf3
	.size __subsf3, . - __subsf3

; FM_PRODUCT: the exact 48-bit product p5..p0 of a2:a1:a0 = r24:r23:r22 and b2:b1:b0 =
; r20:r19:r18, column by column (nine hardware 8x8 multiplies, 48 cycles): p5 r18, p4 r22,
; p3 r26, p2 r25, p1 r21, p0 r31 (a0 and b0 are free once their column 2 is done); r27 is
; the zero of the carries, r1 zero again at the end.  r30 is kept.
.macro FM_PRODUCT
	mul r22, r18
	mov r31, r0
	mov r21, r1
	clr r25
	clr r26
	clr r27
	mul r22, r19
	add r21, r0
	adc r25, r1
	mul r23, r18
	add r21, r0
	adc r25, r1
	adc r26, r27
	mul r22, r20
	clr r22
	add r25, r0
	adc r26, r1
	adc r22, r27
	mul r23, r19
	add r25, r0
	adc r26, r1
	adc r22, r27
	mul r24, r18
	clr r18
	add r25, r0
	adc r26, r1
	adc r22, r27
	mul r23, r20
	add r26, r0
	adc r22, r1
	adc r18, r27
	mul r24, r19
	add r26, r0
	adc r22, r1
	adc r18, r27
	mul r24, r20
	add r22, r0
	adc r18, r1
	clr r1
.endm

; __mulsf3: the exact 48-bit product of the significands (FM_PRODUCT), one normalisation bit,
; then round to nearest even below its guard byte and sticky.  The fast path: both operands
; normal and ea + eb in [128, 380], so that the result's biased exponent ea + eb - 126 (less
; one without the normalisation bit) lies in [1, 254] before the rounding: an 8-bit exponent,
; no underflow, overflow only by the rounding's carry.  Everything else (zeros, subnormal
; operands, infinities, NaN, products near or beyond the range's ends) takes the general
; path: subnormal operands are normalised first (whole bytes, then bits), a tiny result is
; flushed (.Lfm_denorm).
	.global __mulsf3
	.type __mulsf3, @function
.Lfm_gen:
	mov r26, r27		; (in reach of the fast path's tests) r26 ea, r27 eb
	mov r27, r31
	rjmp .Lfm_general
.Lfm_wide:
	; both operands normal (ea r27, eb r31), ea + eb outside [128, 380]: the general product
	; with its 16-bit exponent r31:r30 = ea + eb - 126
	mov r30, r27
	add r30, r31
	ldi r31, 0
	adc r31, r31
	subi r30, 126
	sbci r31, 0
	ori r24, 0x80
	ori r20, 0x80
	rjmp .Lfm_prod
.Lfm_big:
	; both normal, ea + eb > 380: above 381 |a b| >= 2^128, infinity
	brne 1f
	rjmp .Lfm_381
1:	rjmp .Lfa_inf
__mulsf3:
	movw r26, r24
	lsl r26
	rol r27			; ea
	movw r30, r20
	lsl r30
	rol r31			; eb
	eor r25, r21
	bst r25, 7		; T: the product's sign
	cpi r27, 0xff
	breq .Lfm_gen
	cpi r31, 0xff
	breq .Lfm_gen
	tst r27
	breq .Lfm_gen
	tst r31
	breq .Lfm_gen
	mov r30, r27		; r30 = ea + eb - 126 where ea + eb in [128, 380]
	add r30, r31
	brcc 1f
	cpi r30, 125
	brsh .Lfm_big
	subi r30, lo8(-130)
	rjmp 2f
1:	subi r30, 128
	brcs .Lfm_wide
	subi r30, lo8(-2)
2:	ori r24, 0x80
	ori r20, 0x80
	FM_PRODUCT
	sbrc r18, 7
	rjmp 3f
.Lfm_norm:
	lsl r21			; the product below 2^47: one bit left (p0 stays sticky)
	rol r25
	rol r26
	rol r22
	rol r18
	dec r30
3:	sbrs r25, 7		; round: guard r25 bit 7 the half, its rest, p1 and p0 sticky
	rjmp 5f
	andi r25, 0x7f
	or r25, r21
	or r25, r31
	brne 4f
	sbrs r26, 0
	rjmp 5f			; a tie, even
4:	subi r26, 0xff		; + 1 (Z: all three bytes zero, the carry into the next binade)
	sbci r22, 0xff
	sbci r18, 0xff
	breq 6f
5:	mov r25, r30
	mov r24, r18
	lsl r24
	lsr r25
	ror r24
	bld r25, 7
	mov r23, r22
	mov r22, r26
	ret
6:	ldi r18, 0x80
	inc r30
	cpi r30, 0xff
	brne 5b
	rjmp .Lfa_inf
.Lfm_381:
	; ea + eb = 381: infinity where the significands' product is 2 or more, else the fast
	; path's exponent 254 after its normalisation bit
	ori r24, 0x80
	ori r20, 0x80
	FM_PRODUCT
	sbrc r18, 7
	rjmp .Lfa_inf
	ldi r30, 0xff
	rjmp .Lfm_norm
.Lfm_general:
	cpi r26, 0xff
	brne 1f
	rjmp .Lfm_aspecial
1:	cpi r27, 0xff
	brne 2f
	rjmp .Lfm_bspecial
2:	; r31:r30 = ea + eb - 126 (a subnormal's exponent 1 less its normalisation shift)
	ldi r30, lo8(-126)
	ldi r31, hi8(-126)
	tst r26
	breq 3f
	ori r24, 0x80
	rjmp 4f
3:	mov r21, r22
	or r21, r23
	or r21, r24
	breq 30f
	tst r27
	brne 31f
30:	rjmp .Lfm_zero		; a zero, or both subnormal: below the least subnormal's half
31:	ldi r26, 1
32:	tst r24
	brne 33f
	mov r24, r23
	mov r23, r22
	clr r22
	sbiw r30, 8
	rjmp 32b
33:	mov r21, r24		; then the top byte's leading zeros: 4, 2, 1 where they fit
	andi r21, 0xf0
	brne 34f
	lsl r22
	rol r23
	rol r24
	lsl r22
	rol r23
	rol r24
	lsl r22
	rol r23
	rol r24
	lsl r22
	rol r23
	rol r24
	sbiw r30, 4
34:	mov r21, r24
	andi r21, 0xc0
	brne 35f
	lsl r22
	rol r23
	rol r24
	lsl r22
	rol r23
	rol r24
	sbiw r30, 2
35:	sbrc r24, 7
	rjmp 4f
	lsl r22
	rol r23
	rol r24
	sbiw r30, 1
4:	add r30, r26
	adc r31, r1
	tst r27
	breq 5f
	ori r20, 0x80
	rjmp 6f
5:	mov r21, r18
	or r21, r19
	or r21, r20
	brne 51f
	rjmp .Lfm_zero
51:	ldi r27, 1
52:	tst r20
	brne 53f
	mov r20, r19
	mov r19, r18
	clr r18
	sbiw r30, 8
	rjmp 52b
53:	mov r21, r20		; then the top byte's leading zeros: 4, 2, 1 where they fit
	andi r21, 0xf0
	brne 54f
	lsl r18
	rol r19
	rol r20
	lsl r18
	rol r19
	rol r20
	lsl r18
	rol r19
	rol r20
	lsl r18
	rol r19
	rol r20
	sbiw r30, 4
54:	mov r21, r20
	andi r21, 0xc0
	brne 55f
	lsl r18
	rol r19
	rol r20
	lsl r18
	rol r19
	rol r20
	sbiw r30, 2
55:	sbrc r20, 7
	rjmp 6f
	lsl r18
	rol r19
	rol r20
	sbiw r30, 1
6:	add r30, r27
	adc r31, r1
.Lfm_prod:
	; the product p5..p0 of a2:a1:a0 = r24:r23:r22 and b2:b1:b0 = r20:r19:r18
	push r31		; the exponent's high byte (FM_PRODUCT keeps r30)
	FM_PRODUCT
	mov r24, r18
	mov r23, r22
	mov r22, r26
	mov r18, r30		; r19:r18 the exponent
	pop r19
	mov r30, r25		; guard byte p2
	sbrc r24, 7
	rjmp 7f
	lsl r21			; the product below 2^47: one bit left (p0 stays sticky)
	rol r30
	rol r22
	rol r23
	rol r24
	subi r18, 1
	sbci r19, 0
7:	or r31, r21		; sticky: p1 | p0
.Lfm_exp:
	; r24:r23:r22 the significand (leading one at bit 23), r30 guard, r31 sticky, r19:r18
	; the biased exponent (16 bits, signed), T the sign
	tst r19
	brmi .Lfm_denorm	; exponent < 0
	breq 8f
	rjmp .Lfa_inf		; exponent >= 256
8:	cpi r18, 0xff
	brne 9f
	rjmp .Lfa_inf
9:	mov r26, r18
	tst r26
	breq .Lfm_denorm
	rjmp .Lfa_round
.Lfm_denorm:
	; a tiny result (exponent < 1), flushed to the zero of its sign, but for exponent 0 and a
	; significand that the rounding to 24 bits (exponent unbounded) carries to 2^1: the least
	; normal 2^-126 (tininess after rounding, as x86's MXCSR.FTZ detects it): all ones and the
	; guard's half bit set (round to nearest even: the tie rounds the odd significand up)
	tst r19
	brne .Lfm_zero		; exponent < 0
	sbrs r30, 7
	rjmp .Lfm_zero
	mov r26, r22
	and r26, r23
	and r26, r24
	cpi r26, 0xff
	brne .Lfm_zero
	clr r22
	clr r23
	ldi r24, 0x80
	clr r25
	bld r25, 7
	ret
.Lfm_zero:
	clr r25
	clr r24
	clr r23
	clr r22
	bld r25, 7
	ret
.Lfm_aspecial:
	; a infinite or NaN: NaN for a NaN, b NaN or b zero; else infinity
	mov r26, r24
	andi r26, 0x7f
	or r26, r23
	or r26, r22
	brne 20f
	cpi r27, 0xff
	brne 15f
	mov r26, r20
	andi r26, 0x7f
	or r26, r19
	or r26, r18
	brne 20f		; b NaN
	rjmp .Lfa_inf
15:	tst r27
	brne 16f
	mov r26, r20
	andi r26, 0x7f
	or r26, r19
	or r26, r18
	breq 20f		; inf * 0
16:	rjmp .Lfa_inf
.Lfm_bspecial:
	; a finite, b infinite or NaN: NaN for b NaN or a zero, else infinity
	mov r21, r20
	andi r21, 0x7f
	or r21, r19
	or r21, r18
	brne 20f		; b NaN
	tst r26
	brne 17f		; a normal
	mov r21, r24
	or r21, r23
	or r21, r22
	breq 20f		; 0 * inf
17:	rjmp .Lfa_inf
20:	rjmp .Lfa_nan
	.size __mulsf3, . - __mulsf3

; FD_BIT q: one restoring step of the divider: the quotient bit (inverted: the compare's
; borrow) into q, the remainder r25:r24:r23:r22 less b where it is >= b, doubled; FD_BITS q:
; eight of them, unrolled.
.macro FD_BIT q
	cp r22, r18
	cpc r23, r19
	cpc r24, r20
	cpc r25, r1
	brcs .Lfd\@
	sub r22, r18
	sbc r23, r19
	sbc r24, r20
	sbc r25, r1
.Lfd\@:
	rol \q
	lsl r22
	rol r23
	rol r24
	rol r25
.endm
.macro FD_BITS q
	.rept 8
	FD_BIT \q
	.endr
.endm

; __divsf3: the quotient of the significands bit by bit (restoring division, 24 bits, one more
; for the rounding bit, the remainder for sticky), then the multiplier's exponent tail and the
; adder's rounding; subnormal operands normalised first (whole bytes, then 4, 2, 1 bits).
	.global __divsf3
	.type __divsf3, @function
__divsf3:
	mov r0, r25
	eor r0, r21
	bst r0, 7		; T: the quotient's sign
	mov r26, r24
	lsl r26
	mov r26, r25
	rol r26			; ea
	mov r27, r20
	lsl r27
	mov r27, r21
	rol r27			; eb
	cpi r26, 0xff
	brne 1f
	mov r21, r24		; a infinite or NaN: NaN for a NaN or b infinite or NaN
	andi r21, 0x7f
	or r21, r23
	or r21, r22
	brne 90f
	cpi r27, 0xff
	breq 90f
	rjmp .Lfa_inf
1:	cpi r27, 0xff
	brne 2f
	mov r21, r20		; a finite, b infinite (zero) or NaN
	andi r21, 0x7f
	or r21, r19
	or r21, r18
	brne 90f
	rjmp .Lfm_zero
2:	tst r27
	brne 3f
	mov r21, r20		; b zero or subnormal
	or r21, r19
	or r21, r18
	brne 3f
	tst r26			; b zero: NaN for a zero, else infinity
	brne 21f
	mov r21, r24
	or r21, r23
	or r21, r22
	breq 90f
21:	rjmp .Lfa_inf
90:	rjmp .Lfa_nan
3:	; r31:r30 = ea - eb + 127 (a subnormal's exponent 1 less its normalisation shift, plus b's)
	ldi r30, lo8(127)
	ldi r31, hi8(127)
	tst r26
	breq 4f
	ori r24, 0x80
	rjmp 5f
4:	mov r21, r22
	or r21, r23
	or r21, r24
	brne 41f
	rjmp .Lfm_zero		; a zero
41:	ldi r26, 1
42:	tst r24
	brne 43f
	mov r24, r23
	mov r23, r22
	clr r22
	sbiw r30, 8
	rjmp 42b
43:	mov r21, r24
	andi r21, 0xf0
	brne 44f
	lsl r22
	rol r23
	rol r24
	lsl r22
	rol r23
	rol r24
	lsl r22
	rol r23
	rol r24
	lsl r22
	rol r23
	rol r24
	sbiw r30, 4
44:	mov r21, r24
	andi r21, 0xc0
	brne 45f
	lsl r22
	rol r23
	rol r24
	lsl r22
	rol r23
	rol r24
	sbiw r30, 2
45:	sbrc r24, 7
	rjmp 5f
	lsl r22
	rol r23
	rol r24
	sbiw r30, 1
5:	add r30, r26
	adc r31, r1
	tst r27
	breq 6f
	ori r20, 0x80
	rjmp 7f
6:	ldi r27, 1
62:	tst r20
	brne 63f
	mov r20, r19
	mov r19, r18
	clr r18
	adiw r30, 8
	rjmp 62b
63:	mov r21, r20
	andi r21, 0xf0
	brne 64f
	lsl r18
	rol r19
	rol r20
	lsl r18
	rol r19
	rol r20
	lsl r18
	rol r19
	rol r20
	lsl r18
	rol r19
	rol r20
	adiw r30, 4
64:	mov r21, r20
	andi r21, 0xc0
	brne 65f
	lsl r18
	rol r19
	rol r20
	lsl r18
	rol r19
	rol r20
	adiw r30, 2
65:	sbrc r20, 7
	rjmp 7f
	lsl r18
	rol r19
	rol r20
	adiw r30, 1
7:	sub r30, r27
	sbc r31, r1
	; the remainder r25:r24:r23:r22 in [b, 2b): a, doubled where below b (exponent less one)
	clr r25
	cp r22, r18
	cpc r23, r19
	cpc r24, r20
	brsh 8f
	lsl r22
	rol r23
	rol r24
	rol r25
	sbiw r30, 1
8:	FD_BITS r21		; 24 quotient bits, a byte at a time (collected inverted: carry set where r < b)
	FD_BITS r27
	FD_BITS r26
	clr r0
	cp r22, r18		; the rounding bit, the remainder's sticky
	cpc r23, r19
	cpc r24, r20
	cpc r25, r1
	brcs 11f
	sub r22, r18
	sbc r23, r19
	sbc r24, r20
	sbc r25, r1
	inc r0
11:	or r22, r23
	or r22, r24
	or r22, r25
	movw r18, r30
	mov r31, r22
	clr r30
	sbrc r0, 0
	ldi r30, 0x80
	com r26
	com r27
	com r21
	mov r22, r26
	mov r23, r27
	mov r24, r21
	rjmp .Lfm_exp
	.size __divsf3, . - __divsf3

; sqrt, sqrtf: the correctly rounded square root (IEEE-754: bit-exact with the host's sqrtf),
; replacing avr-libc's.  The significand m (subnormals normalised) with the exponent's parity
; gives A = m or 2m in [2^23, 2^25), and the root's significand is the rounded isqrt of
; M = A 2^23: a first root y0 from .Lsq_tab by A's top 8 bits i (192 entries: the chord of the
; root over the interval, raised by half its sagitta, and its slope, S 2^8 + t D with t the next
; 8 bits), one Newton step y1 = y0 + (M - y0^2) K / 2^32 (K = 2^32 / (2 sqrt M) at the
; interval's centre, M - y0^2 from the square's bytes 2 to 4), within 2 of isqrt(M) for every
; A (tests/test_fplib.py checks the whole binade pair); then the exact remainder
; D = y^2 - M (32 bits) moves y to isqrt(M), and the result rounds up where M - y^2 > y (no
; ties: 4M is never an odd square).  Negative operands give NaN (0xffc00000), -0 is -0.
	.pushsection .text.symquad_fplib_sqrt,"ax",@progbits
	.global sqrt
	.type sqrt, @function
	.global sqrtf
	.type sqrtf, @function
.Lsq_tiny:
	; zero: itself; subnormal: normalised, E = 1 - its shift
	mov r26, r24
	or r26, r23
	or r26, r22
	breq 9f
	ldi r27, 1
10:	dec r27
	lsl r22
	rol r23
	rol r24
	brpl 10b
	mov r26, r27
	subi r26, lo8(-127)
	clc
	rjmp .Lsq_e
.Lsq_neg:
	; -0 is itself, every other negative (or a NaN with its sign set) NaN
	or r27, r24
	or r27, r23
	or r27, r22
	breq 9f
	rjmp 11f
.Lsq_inf:
	; +inf itself, NaN the NaN
	mov r26, r24
	andi r26, 0x7f
	or r26, r23
	or r26, r22
	breq 9f
11:	ldi r25, 0xff
	ldi r24, 0xc0
	clr r23
	clr r22
9:	ret
sqrt:
sqrtf:
	movw r26, r24
	lsl r26
	rol r27			; E, C the sign
	brcs .Lsq_neg
	cpi r27, 0xff
	breq .Lsq_inf
	tst r27
	breq .Lsq_tiny
	ori r24, 0x80
	ldi r26, 127
	add r26, r27		; E + 127, its ninth bit in C
.Lsq_e:
	ror r26			; r26 = the result's biased exponent floor((E + 127) / 2)
	clr r21			; W = M >> 16 = A << 7 (r24:r23:r22:r21): m << 8 for E even,
	sbrs r27, 0		; m << 7 for E odd
	rjmp 2f
	lsr r24
	ror r23
	ror r22
	ror r21
2:	mov r30, r24		; the entry of i = A >> 17 = r24 (64..255): RAMPZ:Z = .Lsq_tab + 4 (i - 64)
	clr r31
	lsl r30
	rol r31
	lsl r30
	rol r31
	ldi r27, lo8(.Lsq_tab - 256)
	add r30, r27
	ldi r27, hi8(.Lsq_tab - 256)
	adc r31, r27
	ldi r27, hh8(.Lsq_tab - 256)
	adc r27, r1
	out 0x3b, r27		; RAMPZ
	elpm r18, Z+
	elpm r19, Z+		; S
	elpm r20, Z+		; D
	elpm r25, Z		; K
	clr r24			; zero (i no longer needed)
	mul r23, r20		; y0 = S 2^8 + t D, t = (A >> 9) & 0xff = r23
	mov r20, r19
	mov r19, r18
	mov r18, r0
	add r19, r1
	adc r20, r24		; y0 = r20:r19:r18
	; bytes 2..4 of y0^2 (r27:r31:r30), the products below byte 2 left out but for a0 a1's
	; high byte: 2 (hi(a0 a1) + a0 a2 2^8 + a1 a2 2^16) + a1^2 2^8 + a2^2 2^16
	mul r18, r20
	movw r30, r0
	clr r27
	mul r18, r19
	add r30, r1
	adc r31, r24
	adc r27, r24
	mul r19, r20
	add r31, r0
	adc r27, r1
	lsl r30
	rol r31
	rol r27
	mul r19, r19
	add r30, r0
	adc r31, r1
	adc r27, r24
	mul r20, r20
	add r27, r0
	sub r30, r21		; (y0^2 - M) >> 16 (24 bits, signed), its magnitude times K
	sbc r31, r22
	sbc r27, r23
	bst r27, 7		; T: y0 below the root
	brpl 3f
	com r27
	com r31
	neg r30
	sbci r31, 0xff
	sbci r27, 0xff
3:	mul r30, r25
	mov r23, r1
	mul r31, r25
	add r23, r0
	mov r30, r1
	adc r30, r24
	mul r27, r25
	add r30, r0
	mov r31, r1
	adc r31, r24		; the step (r31:r30) = that product >> 16
	brts 4f
	sub r18, r30
	sbc r19, r31
	sbc r20, r24
	rjmp 5f
4:	add r18, r30
	adc r19, r31
	adc r20, r24		; y1
5:	; D = y1^2 - M, 32 bits (r27:r31:r30:r25): 2 (a0 a1 2^8 + a0 a2 2^16 + lo(a1 a2) 2^24)
	; + a0^2 + a1^2 2^16, less M's bytes 2, 3 (W0, W1; its bytes 0, 1 are zero)
	mul r18, r19
	movw r30, r0
	mul r18, r20
	add r31, r0
	mov r27, r1
	adc r27, r24
	mul r19, r20
	add r27, r0
	lsl r30
	rol r31
	rol r27
	mul r18, r18
	mov r25, r0
	add r30, r1
	adc r31, r24
	adc r27, r24
	mul r19, r19
	add r31, r0
	adc r27, r1
	clr r1
	sub r31, r21
	sbc r27, r22
6:	; D >= 0: y^2 >= M: exact where D = 0, else y - 1 and D - 2 (y - 1) - 1
	brmi 7f
	mov r0, r25
	or r0, r30
	or r0, r31
	or r0, r27
	breq .Lsq_pack
	subi r18, 1
	sbci r19, 0
	sbci r20, 0
	sub r25, r18
	sbc r30, r19
	sbc r31, r20
	sbc r27, r24
	sub r25, r18
	sbc r30, r19
	sbc r31, r20
	sbc r27, r24
	subi r25, 1
	sbci r30, 0
	sbci r31, 0
	sbci r27, 0
	rjmp 6b
7:	; D < 0: T = D + 2y; T < 0: (y + 1)^2 <= M, y + 1 and D + 2y + 1; else y = isqrt(M), and the
	; root rounds up where M - y^2 > y, i.e. T < y
	mov r21, r25
	movw r22, r30
	mov r0, r27
	add r21, r18
	adc r22, r19
	adc r23, r20
	adc r0, r24
	add r21, r18
	adc r22, r19
	adc r23, r20
	adc r0, r24
	brpl 8f
	subi r18, 0xff
	sbci r19, 0xff
	sbci r20, 0xff
	mov r25, r21
	movw r30, r22
	mov r27, r0
	subi r25, 0xff
	sbci r30, 0xff
	sbci r31, 0xff
	sbci r27, 0xff
	rjmp 6b
8:	cp r21, r18
	cpc r22, r19
	cpc r23, r20
	cpc r0, r24
	brcc .Lsq_pack
	subi r18, 0xff
	sbci r19, 0xff
	sbci r20, 0xff
.Lsq_pack:
	clr r1
	movw r22, r18
	mov r24, r20
	lsl r24
	lsr r26
	ror r24
	mov r25, r26
	ret
	.size sqrt, . - sqrt
	.size sqrtf, . - sqrtf
	.popsection
	.pushsection .progmem.symquad_fplib_sqrt,"a",@progbits
.Lsq_tab:
	; per i = 64..255: S (16 bits, little-endian), D, K (tests/test_fplib.py recomputes them)
	.byte 0x00, 0x80, 0xff, 0xff, 0xff, 0x80, 0xfd, 0xfd, 0xfc, 0x81, 0xfb, 0xfb, 0xf7, 0x82, 0xf9, 0xf9
	.byte 0xf1, 0x83, 0xf7, 0xf7, 0xe8, 0x84, 0xf6, 0xf6, 0xde, 0x85, 0xf4, 0xf4, 0xd2, 0x86, 0xf2, 0xf2
	.byte 0xc4, 0x87, 0xf1, 0xf1, 0xb4, 0x88, 0xef, 0xef, 0xa3, 0x89, 0xed, 0xed, 0x90, 0x8a, 0xec, 0xec
	.byte 0x7c, 0x8b, 0xea, 0xea, 0x66, 0x8c, 0xe9, 0xe9, 0x4f, 0x8d, 0xe7, 0xe7, 0x36, 0x8e, 0xe6, 0xe6
	.byte 0x1c, 0x8f, 0xe4, 0xe4, 0x00, 0x90, 0xe3, 0xe3, 0xe3, 0x90, 0xe1, 0xe1, 0xc4, 0x91, 0xe0, 0xe0
	.byte 0xa5, 0x92, 0xdf, 0xdf, 0x83, 0x93, 0xdd, 0xdd, 0x61, 0x94, 0xdc, 0xdc, 0x3d, 0x95, 0xdb, 0xdb
	.byte 0x18, 0x96, 0xda, 0xda, 0xf2, 0x96, 0xd8, 0xd8, 0xca, 0x97, 0xd7, 0xd7, 0xa1, 0x98, 0xd6, 0xd6
	.byte 0x78, 0x99, 0xd5, 0xd5, 0x4c, 0x9a, 0xd4, 0xd4, 0x20, 0x9b, 0xd3, 0xd3, 0xf3, 0x9b, 0xd2, 0xd2
	.byte 0xc5, 0x9c, 0xd0, 0xd0, 0x95, 0x9d, 0xcf, 0xcf, 0x64, 0x9e, 0xce, 0xce, 0x33, 0x9f, 0xcd, 0xcd
	.byte 0x00, 0xa0, 0xcc, 0xcc, 0xcc, 0xa0, 0xcb, 0xcb, 0x98, 0xa1, 0xca, 0xca, 0x62, 0xa2, 0xc9, 0xc9
	.byte 0x2b, 0xa3, 0xc8, 0xc8, 0xf4, 0xa3, 0xc7, 0xc7, 0xbb, 0xa4, 0xc6, 0xc6, 0x81, 0xa5, 0xc6, 0xc6
	.byte 0x47, 0xa6, 0xc5, 0xc5, 0x0c, 0xa7, 0xc4, 0xc4, 0xcf, 0xa7, 0xc3, 0xc3, 0x92, 0xa8, 0xc2, 0xc2
	.byte 0x54, 0xa9, 0xc1, 0xc1, 0x15, 0xaa, 0xc0, 0xc0, 0xd5, 0xaa, 0xbf, 0xbf, 0x95, 0xab, 0xbf, 0xbf
	.byte 0x53, 0xac, 0xbe, 0xbe, 0x11, 0xad, 0xbd, 0xbd, 0xce, 0xad, 0xbc, 0xbc, 0x8a, 0xae, 0xbb, 0xbb
	.byte 0x45, 0xaf, 0xbb, 0xbb, 0x00, 0xb0, 0xba, 0xba, 0xba, 0xb0, 0xb9, 0xb9, 0x73, 0xb1, 0xb8, 0xb8
	.byte 0x2b, 0xb2, 0xb8, 0xb8, 0xe3, 0xb2, 0xb7, 0xb7, 0x9a, 0xb3, 0xb6, 0xb6, 0x50, 0xb4, 0xb5, 0xb5
	.byte 0x05, 0xb5, 0xb5, 0xb5, 0xba, 0xb5, 0xb4, 0xb4, 0x6e, 0xb6, 0xb3, 0xb3, 0x21, 0xb7, 0xb3, 0xb3
	.byte 0xd3, 0xb7, 0xb2, 0xb2, 0x85, 0xb8, 0xb1, 0xb1, 0x37, 0xb9, 0xb1, 0xb1, 0xe7, 0xb9, 0xb0, 0xb0
	.byte 0x97, 0xba, 0xaf, 0xaf, 0x46, 0xbb, 0xaf, 0xaf, 0xf5, 0xbb, 0xae, 0xae, 0xa3, 0xbc, 0xad, 0xad
	.byte 0x51, 0xbd, 0xad, 0xad, 0xfd, 0xbd, 0xac, 0xac, 0xaa, 0xbe, 0xac, 0xac, 0x55, 0xbf, 0xab, 0xab
	.byte 0x00, 0xc0, 0xaa, 0xaa, 0xaa, 0xc0, 0xaa, 0xaa, 0x54, 0xc1, 0xa9, 0xa9, 0xfd, 0xc1, 0xa9, 0xa9
	.byte 0xa6, 0xc2, 0xa8, 0xa8, 0x4e, 0xc3, 0xa7, 0xa7, 0xf6, 0xc3, 0xa7, 0xa7, 0x9d, 0xc4, 0xa6, 0xa6
	.byte 0x43, 0xc5, 0xa6, 0xa6, 0xe9, 0xc5, 0xa5, 0xa5, 0x8e, 0xc6, 0xa5, 0xa5, 0x33, 0xc7, 0xa4, 0xa4
	.byte 0xd7, 0xc7, 0xa4, 0xa4, 0x7b, 0xc8, 0xa3, 0xa3, 0x1e, 0xc9, 0xa3, 0xa3, 0xc1, 0xc9, 0xa2, 0xa2
	.byte 0x63, 0xca, 0xa2, 0xa2, 0x04, 0xcb, 0xa1, 0xa1, 0xa6, 0xcb, 0xa1, 0xa1, 0x46, 0xcc, 0xa0, 0xa0
	.byte 0xe6, 0xcc, 0xa0, 0xa0, 0x86, 0xcd, 0x9f, 0x9f, 0x25, 0xce, 0x9f, 0x9f, 0xc4, 0xce, 0x9e, 0x9e
	.byte 0x62, 0xcf, 0x9e, 0x9e, 0x00, 0xd0, 0x9d, 0x9d, 0x9d, 0xd0, 0x9d, 0x9d, 0x3a, 0xd1, 0x9c, 0x9c
	.byte 0xd7, 0xd1, 0x9c, 0x9c, 0x72, 0xd2, 0x9b, 0x9b, 0x0e, 0xd3, 0x9b, 0x9b, 0xa9, 0xd3, 0x9b, 0x9b
	.byte 0x44, 0xd4, 0x9a, 0x9a, 0xde, 0xd4, 0x9a, 0x9a, 0x77, 0xd5, 0x99, 0x99, 0x11, 0xd6, 0x99, 0x99
	.byte 0xaa, 0xd6, 0x98, 0x98, 0x42, 0xd7, 0x98, 0x98, 0xda, 0xd7, 0x98, 0x98, 0x72, 0xd8, 0x97, 0x97
	.byte 0x09, 0xd9, 0x97, 0x97, 0xa0, 0xd9, 0x96, 0x96, 0x36, 0xda, 0x96, 0x96, 0xcc, 0xda, 0x96, 0x96
	.byte 0x62, 0xdb, 0x95, 0x95, 0xf7, 0xdb, 0x95, 0x95, 0x8b, 0xdc, 0x94, 0x94, 0x20, 0xdd, 0x94, 0x94
	.byte 0xb4, 0xdd, 0x94, 0x94, 0x47, 0xde, 0x93, 0x93, 0xdb, 0xde, 0x93, 0x93, 0x6e, 0xdf, 0x92, 0x92
	.byte 0x00, 0xe0, 0x92, 0x92, 0x92, 0xe0, 0x92, 0x92, 0x24, 0xe1, 0x91, 0x91, 0xb5, 0xe1, 0x91, 0x91
	.byte 0x46, 0xe2, 0x91, 0x91, 0xd7, 0xe2, 0x90, 0x90, 0x67, 0xe3, 0x90, 0x90, 0xf7, 0xe3, 0x90, 0x90
	.byte 0x87, 0xe4, 0x8f, 0x8f, 0x16, 0xe5, 0x8f, 0x8f, 0xa5, 0xe5, 0x8f, 0x8f, 0x33, 0xe6, 0x8e, 0x8e
	.byte 0xc1, 0xe6, 0x8e, 0x8e, 0x4f, 0xe7, 0x8d, 0x8d, 0xdd, 0xe7, 0x8d, 0x8d, 0x6a, 0xe8, 0x8d, 0x8d
	.byte 0xf7, 0xe8, 0x8c, 0x8c, 0x83, 0xe9, 0x8c, 0x8c, 0x0f, 0xea, 0x8c, 0x8c, 0x9b, 0xea, 0x8c, 0x8c
	.byte 0x27, 0xeb, 0x8b, 0x8b, 0xb2, 0xeb, 0x8b, 0x8b, 0x3d, 0xec, 0x8b, 0x8b, 0xc7, 0xec, 0x8a, 0x8a
	.byte 0x52, 0xed, 0x8a, 0x8a, 0xdb, 0xed, 0x8a, 0x8a, 0x65, 0xee, 0x89, 0x89, 0xee, 0xee, 0x89, 0x89
	.byte 0x77, 0xef, 0x89, 0x89, 0x00, 0xf0, 0x88, 0x88, 0x88, 0xf0, 0x88, 0x88, 0x10, 0xf1, 0x88, 0x88
	.byte 0x98, 0xf1, 0x87, 0x87, 0x20, 0xf2, 0x87, 0x87, 0xa7, 0xf2, 0x87, 0x87, 0x2e, 0xf3, 0x87, 0x87
	.byte 0xb4, 0xf3, 0x86, 0x86, 0x3b, 0xf4, 0x86, 0x86, 0xc1, 0xf4, 0x86, 0x86, 0x47, 0xf5, 0x85, 0x85
	.byte 0xcc, 0xf5, 0x85, 0x85, 0x51, 0xf6, 0x85, 0x85, 0xd6, 0xf6, 0x85, 0x85, 0x5b, 0xf7, 0x84, 0x84
	.byte 0xdf, 0xf7, 0x84, 0x84, 0x63, 0xf8, 0x84, 0x84, 0xe7, 0xf8, 0x84, 0x84, 0x6a, 0xf9, 0x83, 0x83
	.byte 0xee, 0xf9, 0x83, 0x83, 0x71, 0xfa, 0x83, 0x83, 0xf3, 0xfa, 0x82, 0x82, 0x76, 0xfb, 0x82, 0x82
	.byte 0xf8, 0xfb, 0x82, 0x82, 0x7a, 0xfc, 0x82, 0x82, 0xfb, 0xfc, 0x81, 0x81, 0x7d, 0xfd, 0x81, 0x81
	.byte 0xfe, 0xfd, 0x81, 0x81, 0x7f, 0xfe, 0x81, 0x81, 0x00, 0xff, 0x80, 0x80, 0x80, 0xff, 0x80, 0x80
	.popsection
	.previous
