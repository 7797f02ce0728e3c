/* cfmmr_decimal.c - a decimal number's text to the nearest double, exactly.
 *
 * The number is D * 10^E, D the integer of its digits. With U = D * 10^max(E, 0)
 * and V = 10^max(-E, 0) as big integers, the double is q * 2^s for the s that
 * puts the quotient q = floor(U / (V 2^s)) in [2^52, 2^53) (s >= -1074: below,
 * the subnormals), q rounded up when the remainder is more than half of the
 * divisor, or exactly half and q odd (ties to even). Every step is exact integer
 * arithmetic, so no floating-point operation rounds anything. */
#include "cfmmr_decimal.h"

#include <stdint.h>
#include <string.h>

/* The bits the big integers need: D < 10^1023 (3399 bits); numbers of at least
 * 10^310 are HUGE_VAL and of less than 10^-324 are 0 before any big integer is
 * made, so 10^-E < 10^(1023 + 323) (4472 bits), and the divisor shifted for the
 * quotient's 54 bits and the shifted dividend stay below 2^4530: 142 words. */
#define WORDS 144

typedef struct {
    int n;                /* words in use; w[n - 1] != 0, or n == 0 for zero */
    uint32_t w[WORDS];    /* little-endian */
} Big;

/* x = x * m + a; 1 if it does not fit. */
static int big_mul_add(Big *x, uint32_t m, uint32_t a)
{
    uint64_t carry = a;
    int i;
    for (i = 0; i < x->n; ++i) {
        carry += (uint64_t)x->w[i] * m;
        x->w[i] = (uint32_t)carry;
        carry >>= 32;
    }
    if (carry != 0) {
        if (x->n == WORDS)
            return 1;
        x->w[x->n++] = (uint32_t)carry;
    }
    return 0;
}

/* x = x * 2^bits; 1 if it does not fit. */
static int big_shl(Big *x, int bits)
{
    int words = bits / 32, b = bits % 32, i, n;
    uint32_t top;
    if (x->n == 0)
        return 0;
    top = b != 0 ? x->w[x->n - 1] >> (32 - b) : 0;
    n = x->n + words + (top != 0);
    if (n > WORDS)
        return 1;
    if (top != 0)
        x->w[n - 1] = top;
    for (i = x->n - 1; i >= 0; --i)   /* from the top: every word is read before it is written */
        x->w[i + words] = (x->w[i] << b) | (b != 0 && i > 0 ? x->w[i - 1] >> (32 - b) : 0);
    memset(x->w, 0, (size_t)words * sizeof x->w[0]);
    x->n = n;
    return 0;
}

/* x = x / 2 (x even wherever it is used: no bit is lost). */
static void big_shr1(Big *x)
{
    int i;
    for (i = 0; i < x->n; ++i)
        x->w[i] = (x->w[i] >> 1) | (i + 1 < x->n ? x->w[i + 1] << 31 : 0);
    if (x->n > 0 && x->w[x->n - 1] == 0)
        --x->n;
}

static int big_cmp(const Big *a, const Big *b)
{
    int i;
    if (a->n != b->n)
        return a->n < b->n ? -1 : 1;
    for (i = a->n - 1; i >= 0; --i)
        if (a->w[i] != b->w[i])
            return a->w[i] < b->w[i] ? -1 : 1;
    return 0;
}

/* a = a - b, a >= b. */
static void big_sub(Big *a, const Big *b)
{
    uint64_t borrow = 0;
    int i;
    for (i = 0; i < a->n; ++i) {
        uint64_t d = (uint64_t)a->w[i] - (i < b->n ? b->w[i] : 0) - borrow;
        a->w[i] = (uint32_t)d;
        borrow = d >> 63;   /* a wrapped difference has its top bit set */
    }
    while (a->n > 0 && a->w[a->n - 1] == 0)
        --a->n;
}

static int big_bits(const Big *x)
{
    int bits = 0;
    uint32_t top;
    if (x->n == 0)
        return 0;
    for (top = x->w[x->n - 1]; top != 0; top >>= 1)
        ++bits;
    return 32 * (x->n - 1) + bits;
}

static double from_bits(uint64_t bits)
{
    double out;
    memcpy(&out, &bits, sizeof out);
    return out;
}

#define SIGN_BIT ((uint64_t)1 << 63)
#define INF_BITS ((uint64_t)0x7FF << 52)
#define NAN_BITS ((uint64_t)0xFFF << 51)

double cfmmr_decimal_to_double(const char *c, size_t n)
{
    Big num = {0, {0}}, den = {1, {1}}, u, t;
    size_t i = 0;
    int point = 0, digits = 0, e10 = 0, s, b, k, cmp;
    uint64_t sign = 0, q = 0, bits;
    if (i < n && (c[i] == '+' || c[i] == '-'))
        sign = c[i++] == '-' ? SIGN_BIT : 0;
    for (; i < n && c[i] != 'e' && c[i] != 'E'; ++i) {
        if (c[i] == '.') {
            point = 1;
            continue;
        }
        e10 -= point;
        if (digits > 0 || c[i] != '0') {   /* leading zeros are no digits of D */
            if (big_mul_add(&num, 10, (uint32_t)(c[i] - '0')))
                return from_bits(NAN_BITS);
            ++digits;
        }
    }
    if (i < n) {   /* the exponent, held below 10^6: beyond, the number is 0 or HUGE_VAL as well */
        int negative = 0, e = 0;
        ++i;
        if (i < n && (c[i] == '+' || c[i] == '-'))
            negative = c[i++] == '-';
        for (; i < n; ++i)
            if (e < 100000)
                e = 10 * e + (c[i] - '0');
        e10 += negative ? -e : e;
    }
    /* 10^(digits - 1 + e10) <= the number < 10^(digits + e10) */
    if (digits == 0 || digits + e10 <= -324)   /* below half the smallest subnormal, 2^-1075 */
        return from_bits(sign);
    if (digits + e10 > 310)                     /* above the largest double */
        return from_bits(sign | INF_BITS);
    for (k = 0; k < e10; ++k)
        if (big_mul_add(&num, 10, 0))
            return from_bits(NAN_BITS);
    for (k = e10; k < 0; ++k)
        if (big_mul_add(&den, 10, 0))
            return from_bits(NAN_BITS);
    s = big_bits(&num) - big_bits(&den) - 53;   /* num / den / 2^s in (2^52, 2^54) */
    if (s < -1074)
        s = -1074;
    for (;;) {
        u = num;
        t = den;
        if (big_shl(s >= 0 ? &t : &u, s >= 0 ? s : -s) || big_shl(&t, 53))
            return from_bits(NAN_BITS);
        /* q = floor(u / (t / 2^53)): its bits from the 54th down, t halved as it goes */
        for (q = 0, b = 53; b >= 0; --b) {
            if (big_cmp(&u, &t) >= 0) {
                big_sub(&u, &t);
                q |= (uint64_t)1 << b;
            }
            if (b > 0)
                big_shr1(&t);
        }
        if (q < (uint64_t)1 << 53)
            break;
        ++s;   /* a 54-bit quotient: once more, one bit lower */
    }
    if (big_shl(&u, 1))   /* u < t: twice the remainder against the divisor */
        return from_bits(NAN_BITS);
    cmp = big_cmp(&u, &t);
    if (cmp > 0 || (cmp == 0 && (q & 1) != 0))
        ++q;
    /* q * 2^s: the biased exponent s + 1075 and q's 52 bits below its leading one
     * (a subnormal: s = -1074 and q < 2^52); a carry out of q is the next binade. */
    bits = ((uint64_t)(s + 1074) << 52) + q;
    return from_bits(sign | (bits < INF_BITS ? bits : INF_BITS));
}
