// Decimal text of doubles from double-conversion's digits (core.h,
// deco_format_shortest, deco_decimal_of, deco_format_decimal_product).
//
// DoubleToAscii(SHORTEST) gives the fewest significant digits that read back
// as the double, and the decimal point's place; the layout is printf's %g
// for precision P = 17 (C11 7.21.6.1): with X the exponent of the first
// digit, fixed notation when P > X >= -4, else d.ddde+XX (at least two
// exponent digits), no trailing zeros.  Non-finite values (never written by
// a run; a safeguard) go to snprintf.  The only C++ in decosim: the library
// has no C interface.
#include <double-conversion/double-conversion.h>

#include <cmath>
#include <cstdio>

namespace {

const int P = 17;

int put_exponent(char *o, int x) {
  int n = 0;
  o[n++] = 'e';
  o[n++] = x < 0 ? '-' : '+';
  unsigned u = x < 0 ? (unsigned)-x : (unsigned)x;
  char d[4];
  int nd = 0;
  do {
    d[nd++] = (char)('0' + u % 10u);
    u /= 10u;
  } while (u);
  if (nd < 2) d[nd++] = '0';
  while (nd) o[n++] = d[--nd];
  return n;
}

// printf's %g layout for P = 17 of the significant digits dig[0..len) (no
// trailing zeros) with the decimal point after `point` of them.
int layout(bool neg, const char *dig, int len, int point, char *buf) {
  int n = 0;
  if (neg) buf[n++] = '-';
  int x = point - 1;
  if (x < P && x >= -4) {
    if (x >= 0) {
      for (int i = 0; i <= x; i++) buf[n++] = i < len ? dig[i] : '0';
      if (len > x + 1) {
        buf[n++] = '.';
        for (int i = x + 1; i < len; i++) buf[n++] = dig[i];
      }
    } else {
      buf[n++] = '0';
      buf[n++] = '.';
      for (int i = 0; i < -x - 1; i++) buf[n++] = '0';
      for (int i = 0; i < len; i++) buf[n++] = dig[i];
    }
  } else {
    buf[n++] = dig[0];
    if (len > 1) {
      buf[n++] = '.';
      for (int i = 1; i < len; i++) buf[n++] = dig[i];
    }
    n += put_exponent(buf + n, x);
  }
  buf[n] = '\0';
  return n;
}

int zero(double v, char *buf) {
  int n = 0;
  if (std::signbit(v)) buf[n++] = '-';
  buf[n++] = '0';
  buf[n] = '\0';
  return n;
}

}  // namespace

extern "C" int deco_format_shortest(double v, char *buf) {
  using double_conversion::DoubleToStringConverter;
  if (!(v - v == 0.0)) return std::snprintf(buf, 32, "%.17g", v);
  if (v == 0.0) return zero(v, buf);
  char dig[P + 2];
  bool neg = false;
  int len = 0, point = 0;
  DoubleToStringConverter::DoubleToAscii(v, DoubleToStringConverter::SHORTEST, 0, dig,
                                         (int)sizeof dig, &neg, &len, &point);
  return layout(neg, dig, len, point, buf);
}

extern "C" int deco_decimal_of(double v, unsigned long long *digits, int *exp10) {
  using double_conversion::DoubleToStringConverter;
  if (!(v - v == 0.0) || v < 0.0) return -1;
  if (v == 0.0) {
    *digits = 0;
    *exp10 = 0;
    return 0;
  }
  char dig[P + 2];
  bool neg = false;
  int len = 0, point = 0;
  DoubleToStringConverter::DoubleToAscii(v, DoubleToStringConverter::SHORTEST, 0, dig,
                                         (int)sizeof dig, &neg, &len, &point);
  unsigned long long d = 0;
  for (int i = 0; i < len; i++) d = 10u * d + (unsigned)(dig[i] - '0');
  *digits = d;
  *exp10 = point - len;
  return 0;
}

extern "C" int deco_format_decimal_product(unsigned long long k, unsigned long long digits,
                                           int exp10, char *buf) {
  __extension__ typedef unsigned __int128 u128;
  u128 m = (u128)k * digits;
  if (m == 0) return zero(0.0, buf);
  char rev[48];
  int len = 0;
  while (m) {
    rev[len++] = (char)('0' + (unsigned)(m % 10u));
    m /= 10u;
  }
  // Trailing zeros of the product move into the exponent.
  int skip = 0;
  while (skip < len - 1 && rev[skip] == '0') skip++;
  char dig[48];
  int nd = 0;
  for (int i = len - 1; i >= skip; i--) dig[nd++] = rev[i];
  return layout(false, dig, nd, len + exp10, buf);
}
