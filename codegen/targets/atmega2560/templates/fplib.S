; IEEE-754 binary32 add and subtract, round to nearest even, gradual underflow (subnormal
; operands and results exact, as the host computes them): symquad's replacement of avr-libc's
; __addsf3/__subsf3, with alignment and normalisation shifts by whole bytes (a move) and at most
; 7 single bits, so that the worst case lies close to the typical one.
; avr-gcc ABI: a in r25:r22, b in r21:r18, the result in r25:r22; r18-r27, r30, r31, r0 and T
; are clobbered, r1 (zero) is kept.
; Registers: r26 the result's exponent, r27 the exponent difference, r30 the guard byte,
; r31 sticky (nonzero: bits lost below the guard byte), T the result's sign, r0 bit 7: the
; operation is an effective subtraction.  NaN results are 0xffc00000.
	.section .text.symquad_addsf3,"ax",@progbits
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
	; biased exponents
	mov r26, r24
	lsl r26
	mov r26, r25
	rol r26
	mov r27, r20
	lsl r27
	mov r27, r21
	rol r27
	cpi r26, 0xff
	brne 2f
	rjmp .Lfa_special
2:	tst r26
	brne 3f
	rjmp .Lfa_tiny
3:	tst r27
	breq 4f
	ori r20, 0x80
	rjmp 5f
4:	; b zero or subnormal
	mov r30, r18
	or r30, r19
	or r30, r20
	brne 41f
	ret			; b is zero: a (unchanged bits) is the sum
41:	ldi r27, 1
5:	ori r24, 0x80
	; the exponent difference d = ea - eb, 0..253
	neg r27
	add r27, r26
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
6:	; b >>= d mod 8 (into the guard byte: nothing lost), then by whole bytes
	sbrs r27, 0
	rjmp 7f
	lsr r20
	ror r19
	ror r18
	ror r30
7:	sbrs r27, 1
	rjmp 8f
	lsr r20
	ror r19
	ror r18
	ror r30
	lsr r20
	ror r19
	ror r18
	ror r30
8:	sbrs r27, 2
	rjmp 9f
	lsr r20
	ror r19
	ror r18
	ror r30
	lsr r20
	ror r19
	ror r18
	ror r30
	lsr r20
	ror r19
	ror r18
	ror r30
	lsr r20
	ror r19
	ror r18
	ror r30
9:	subi r27, 8
	brcs .Lfa_aligned
	or r31, r30
	mov r30, r18
	mov r18, r19
	mov r19, r20
	clr r20
	rjmp 9b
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
19:	; normalise: whole bytes while the top byte is zero and the exponent allows, then bits
	mov r27, r24
	or r27, r23
	or r27, r22
	or r27, r30
	or r27, r31
	brne 11f
	rjmp .Lfa_zero
11:	tst r24
	brne 12f
	cpi r26, 9
	brlo 12f
	mov r24, r23
	mov r23, r22
	mov r22, r30
	clr r30
	subi r26, 8
	rjmp 11b
12:	; then at most 7 bits (the leading zeros of the top byte, or the exponent less one where
	; that is fewer: a subnormal result): 4, 2 and 1 where each fits
	mov r27, r24
	andi r27, 0xf0
	brne 17f
	cpi r26, 5
	brlo 17f
	lsl r30
	rol r22
	rol r23
	rol r24
	lsl r30
	rol r22
	rol r23
	rol r24
	lsl r30
	rol r22
	rol r23
	rol r24
	lsl r30
	rol r22
	rol r23
	rol r24
	subi r26, 4
17:	mov r27, r24
	andi r27, 0xc0
	brne 18f
	cpi r26, 3
	brlo 18f
	lsl r30
	rol r22
	rol r23
	rol r24
	lsl r30
	rol r22
	rol r23
	rol r24
	subi r26, 2
18:	sbrc r24, 7
	rjmp .Lfa_round
	cpi r26, 2
	brlo .Lfa_round		; exponent 1 and no leading one: a subnormal result
	lsl r30
	rol r22
	rol r23
	rol r24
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
	.previous
