/* cfmmr_decimal.h - a decimal number's text to the nearest double, exactly.
 *
 * The C library's strtod is not used for the String parameters: mingw-w64 links
 * its own C99 strtod (gdtoa, about 20 KB of the win64 DLL's code) in place of
 * msvcrt's, which is not correctly rounded, and strtod reads the host's locale.
 * This conversion is exact integer arithmetic on the decimal's digits, so its
 * result is float() of the same text on every platform and in every locale and
 * floating-point rounding mode: the nearest double, ties to even, -0 kept, HUGE_VAL
 * past the largest double, subnormals and 0 below the smallest normal one
 * (tests/fmus/test_decimal.py holds it to Python's float()).
 */
#ifndef CFMMR_DECIMAL_H
#define CFMMR_DECIMAL_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The longest text cfmmr_decimal_to_double converts (its big integers hold the
 * exact value of any such number). */
#define CFMMR_DECIMAL_MAX 1023

/* The double nearest the decimal number in c[0 .. n), n <= CFMMR_DECIMAL_MAX, of
 * the form [+-]? (digits ['.' digits?] | '.' digits) ([eE] [+-]? digits)? ('.' the
 * decimal point), which the caller has scanned. NaN only where the big integers
 * could not hold the value, which no text of at most CFMMR_DECIMAL_MAX characters
 * needs (tests/fmus/test_decimal.py converts the largest ones). */
double cfmmr_decimal_to_double(const char *c, size_t n);

#ifdef __cplusplus
}
#endif

#endif /* CFMMR_DECIMAL_H */
