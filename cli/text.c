/* Display width of UTF-8 text for aligned tables (cli.h, cli_text_width).
 *
 * A table padded by bytes shifts a row by one column for every extra byte
 * of a multi-byte character: a unit "°C/s" is 5 bytes and 4 columns.  The
 * width here counts code points, 2 for the East Asian Wide and Fullwidth
 * ranges and 0 for combining marks, from a built-in table (Unicode 15's
 * EastAsianWidth.txt, W and F, merged into ranges; the combining blocks of
 * general category Mn that text in a unit is likely to hold), so that it does
 * not depend on the locale, which wcwidth(3) does (and the C locale, which
 * decosim runs in, gives -1 for every non-ASCII character).  A byte that is
 * not valid UTF-8 counts as one column, as a terminal shows a replacement. */
#include "cli.h"

#include <stdint.h>
#include <string.h>

typedef struct span {
  uint32_t lo, hi;
} span;

static const span wide[] = {
    {0x1100, 0x115F},   {0x231A, 0x231B},   {0x2329, 0x232A},   {0x23E9, 0x23EC},
    {0x23F0, 0x23F0},   {0x23F3, 0x23F3},   {0x25FD, 0x25FE},   {0x2614, 0x2615},
    {0x2648, 0x2653},   {0x267F, 0x267F},   {0x2693, 0x2693},   {0x26A1, 0x26A1},
    {0x26AA, 0x26AB},   {0x26BD, 0x26BE},   {0x26C4, 0x26C5},   {0x26CE, 0x26CE},
    {0x26D4, 0x26D4},   {0x26EA, 0x26EA},   {0x26F2, 0x26F3},   {0x26F5, 0x26F5},
    {0x26FA, 0x26FA},   {0x26FD, 0x26FD},   {0x2705, 0x2705},   {0x270A, 0x270B},
    {0x2728, 0x2728},   {0x274C, 0x274C},   {0x274E, 0x274E},   {0x2753, 0x2755},
    {0x2757, 0x2757},   {0x2795, 0x2797},   {0x27B0, 0x27B0},   {0x27BF, 0x27BF},
    {0x2B1B, 0x2B1C},   {0x2B50, 0x2B50},   {0x2B55, 0x2B55},   {0x2E80, 0x303E},
    {0x3041, 0x33FF},   {0x3400, 0x4DBF},   {0x4E00, 0x9FFF},   {0xA000, 0xA4C6},
    {0xA960, 0xA97C},   {0xAC00, 0xD7A3},   {0xF900, 0xFAFF},   {0xFE10, 0xFE19},
    {0xFE30, 0xFE6B},   {0xFF01, 0xFF60},   {0xFFE0, 0xFFE6},   {0x16FE0, 0x16FE4},
    {0x17000, 0x187F7}, {0x18800, 0x18CD5}, {0x1B000, 0x1B2FB}, {0x1F004, 0x1F004},
    {0x1F0CF, 0x1F0CF}, {0x1F18E, 0x1F18E}, {0x1F191, 0x1F19A}, {0x1F200, 0x1F202},
    {0x1F210, 0x1F23B}, {0x1F240, 0x1F248}, {0x1F250, 0x1F251}, {0x1F260, 0x1F265},
    {0x1F300, 0x1F320}, {0x1F32D, 0x1F335}, {0x1F337, 0x1F37C}, {0x1F37E, 0x1F393},
    {0x1F3A0, 0x1F3CA}, {0x1F3CF, 0x1F3D3}, {0x1F3E0, 0x1F3F0}, {0x1F3F4, 0x1F3F4},
    {0x1F3F8, 0x1F43E}, {0x1F440, 0x1F440}, {0x1F442, 0x1F4FC}, {0x1F4FF, 0x1F53D},
    {0x1F54B, 0x1F54E}, {0x1F550, 0x1F567}, {0x1F57A, 0x1F57A}, {0x1F595, 0x1F596},
    {0x1F5A4, 0x1F5A4}, {0x1F5FB, 0x1F64F}, {0x1F680, 0x1F6C5}, {0x1F6CC, 0x1F6CC},
    {0x1F6D0, 0x1F6D2}, {0x1F6D5, 0x1F6D7}, {0x1F6EB, 0x1F6EC}, {0x1F6F4, 0x1F6FC},
    {0x1F7E0, 0x1F7EB}, {0x1F90C, 0x1F93A}, {0x1F93C, 0x1F945}, {0x1F947, 0x1F9FF},
    {0x1FA70, 0x1FAFF}, {0x20000, 0x2FFFD}, {0x30000, 0x3FFFD},
};

static const span zero[] = {
    {0x0300, 0x036F}, {0x0483, 0x0489}, {0x0591, 0x05BD}, {0x0610, 0x061A},
    {0x064B, 0x065F}, {0x1AB0, 0x1AFF}, {0x1DC0, 0x1DFF}, {0x200B, 0x200F},
    {0x20D0, 0x20FF}, {0xFE00, 0xFE0F}, {0xFE20, 0xFE2F},
};

static int in(const span *t, size_t n, uint32_t c) {
  size_t lo = 0, hi = n;
  while (lo < hi) {
    size_t mid = lo + (hi - lo) / 2;
    if (c < t[mid].lo) hi = mid;
    else if (c > t[mid].hi) lo = mid + 1;
    else return 1;
  }
  return 0;
}

/* The code point at s (advancing *len bytes), or -1 for a byte that does
 * not start a valid sequence (*len = 1). */
static long decode(const unsigned char *s, size_t *len) {
  unsigned b = s[0];
  int n = b < 0x80 ? 1 : (b >> 5) == 6 ? 2 : (b >> 4) == 14 ? 3 : (b >> 3) == 30 ? 4 : 0;
  *len = 1;
  if (n == 0) return -1;
  long c = n == 1 ? (long)b : (long)(b & (0x7Fu >> n));
  for (int i = 1; i < n; i++) {
    if ((s[i] & 0xC0u) != 0x80u) return -1;
    c = (c << 6) | (long)(s[i] & 0x3Fu);
  }
  static const long min[] = {0, 0, 0x80, 0x800, 0x10000};
  if (c < min[n] || c > 0x10FFFF || (c >= 0xD800 && c <= 0xDFFF)) return -1;
  *len = (size_t)n;
  return c;
}

size_t cli_text_width(const char *s) {
  size_t w = 0;
  const unsigned char *p = (const unsigned char *)s;
  while (*p) {
    size_t len;
    long c = decode(p, &len);
    p += len;
    if (c < 0) w++;
    else if (in(zero, sizeof zero / sizeof zero[0], (uint32_t)c)) continue;
    else w += in(wide, sizeof wide / sizeof wide[0], (uint32_t)c) ? 2 : 1;
  }
  return w;
}

void cli_text_pad(FILE *out, const char *s, size_t width, int right) {
  size_t w = cli_text_width(s);
  if (right)
    for (; w < width; w++) fputc(' ', out);
  fputs(s, out);
  if (!right)
    for (; w < width; w++) fputc(' ', out);
}
