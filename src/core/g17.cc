// "%.17g" from double-conversion's digits (core.h, deco_format_g17).
//
// DoubleToAscii(PRECISION, 17) gives the 17 correctly rounded significant
// digits and the decimal point's place; the layout is printf's %g for
// precision P = 17 (C11 7.21.6.1): with X the exponent of the first digit,
// fixed notation when P > X >= -4, else d.ddde+XX (at least two exponent
// digits), trailing zeros and a trailing point removed.  Non-finite values
// (never written by a run; a safeguard) go to snprintf.  The only C++ in
// decosim: the library has no C interface.
//
// Ties.  double-conversion rounds a value exactly halfway between two
// 17-digit numbers up; glibc rounds it to even (769 of 2 million random
// doubles differed).  A tie needs the exact decimal expansion of v to have
// exactly 18 significant digits, the last a 5.  With v = M 2^u, M odd:
// - u < 0: v = M 5^-u / 10^-u, and M 5^-u is odd, so its last digit is 5
//   and it has no trailing zero: a tie is exactly 1e17 <= M 5^-u < 1e18,
//   which needs -u <= 25 (5^26 has 19 digits);
// - u >= 0: v is an integer; a tie makes it a multiple of 5 (its expansion
//   is 17 digits, a 5, zeros), so M is, and v >= 1e17.
// Those few go to snprintf: the bits of every other value are unaffected.
#include <double-conversion/double-conversion.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>

extern "C" int deco_format_g17(double v, char *buf);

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

// Whether v (finite, nonzero) may lie halfway between two 17-digit numbers.
bool maybe_tie(double v) {
  std::uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  int e = (int)((b >> 52) & 0x7ff);
  std::uint64_t m = b & ((1ull << 52) - 1);
  if (e == 0) return false;  // subnormal: u = -1074, far below -25
  m |= 1ull << 52;
  int u = e - 1075;
  int z = __builtin_ctzll(m);
  m >>= z;
  u += z;
  if (u >= 0) return m % 5u == 0 && (v >= 1e17 || v <= -1e17);
  if (u < -25) return false;
  std::uint64_t p5 = 1;
  for (int i = 0; i < -u; i++) p5 *= 5u;
  const std::uint64_t lo = 100000000000000000ull, hi = 1000000000000000000ull;
  return m >= (lo + p5 - 1) / p5 && m <= (hi - 1) / p5;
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

extern "C" int deco_format_g17(double v, char *buf) {
  using double_conversion::DoubleToStringConverter;
  if (!(v - v == 0.0) || (v != 0.0 && maybe_tie(v))) return std::snprintf(buf, 32, "%.17g", v);
  if (v == 0.0) return zero(v, buf);
  char dig[P + 2];
  bool neg = false;
  int len = 0, point = 0;
  DoubleToStringConverter::DoubleToAscii(v, DoubleToStringConverter::PRECISION, P, dig,
                                         (int)sizeof dig, &neg, &len, &point);
  // Trailing zeros carry nothing in %g.
  while (len > 1 && dig[len - 1] == '0') len--;
  return layout(neg, dig, len, point, buf);
}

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
