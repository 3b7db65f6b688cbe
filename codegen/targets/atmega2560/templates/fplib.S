; IEEE-754 binary32 add, subtract, multiply and divide, round to nearest even, gradual underflow
; (subnormal operands and results exact, as the host computes them): symquad's replacement of
; avr-libc's __addsf3, __subsf3, __mulsf3 and __divsf3, with every shift by whole bytes (a move)
; and at most 7 single bits (steps of 4, 2 and 1), so that the worst case lies close to the
; typical one.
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
	clr r26			; no leading one (exponent 1): subnormal, exponent field 0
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
	; a (and so b) zero or subnormal: the magnitudes' bit patterns add and subtract exactly
	; (a carry into the exponent field is the normal result)
	sbrc r0, 7
	rjmp 14f
	add r22, r18
	adc r23, r19
	adc r24, r20
	clr r25
	bld r25, 7
	ret
14:	sub r22, r18
	sbc r23, r19
	sbc r24, r20
	clr r25
	mov r27, r22
	or r27, r23
	or r27, r24
	breq 15f
	bld r25, 7
15:	ret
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
; path: subnormal operands are normalised first (whole bytes, then bits), a subnormal result
; is shifted right by whole bytes and at most 7 bits (4, 2, 1) before the adder's rounding.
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
	; a subnormal result: right by s = 1 - exponent, then exponent 1 (field 0 unless the
	; rounding carries into the leading bit); s >= 25 is below half the least subnormal: zero
	ldi r26, 1
	clr r27
	sub r26, r18
	sbc r27, r19
	tst r27
	brne .Lfm_zero
	cpi r26, 25
	brsh .Lfm_zero
	clr r21			; the bits out of the guard byte, then into sticky
	sbrs r26, 0
	rjmp 10f
	lsr r24
	ror r23
	ror r22
	ror r30
	ror r21
10:	sbrs r26, 1
	rjmp 11f
	lsr r24
	ror r23
	ror r22
	ror r30
	ror r21
	lsr r24
	ror r23
	ror r22
	ror r30
	ror r21
11:	sbrs r26, 2
	rjmp 12f
	lsr r24
	ror r23
	ror r22
	ror r30
	ror r21
	lsr r24
	ror r23
	ror r22
	ror r30
	ror r21
	lsr r24
	ror r23
	ror r22
	ror r30
	ror r21
	lsr r24
	ror r23
	ror r22
	ror r30
	ror r21
12:	or r31, r21
13:	subi r26, 8
	brcs 14f
	or r31, r30
	mov r30, r22
	mov r22, r23
	mov r23, r24
	clr r24
	rjmp 13b
14:	ldi r26, 1
	rjmp .Lfa_round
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
	.previous
