/* The statement rules of the parser (GRAMMAR.md, "Statements"), one function
 * per rule with the rule as its first comment, and the parser's plumbing.
 *
 * Recursive descent without longjmp: every rule returns a status (or a node,
 * NULL on error) and the first error stops the parse.  Statement and argument
 * words are contextual (only `s` is reserved), so they are compared as NAME
 * tokens here.  The parser asks the lexer for a special mode exactly where a
 * contextual token may come: WORD after `method =` and its kin, UNIT_TEXT
 * after an output's signal. */
#include "decosim/experiment.h"
#include "lang_impl.h"

#include <limits.h>
#include <stdio.h>
#include <string.h>

/* ---- Plumbing ---- */

deco_loc p_loc(const parser *p, int line, int col) {
  deco_loc l = {p->path, line, col};
  return l;
}

int p_advance(parser *p, int mode) {
  if (p->has_peek) {
    p->tok = p->peek;
    p->has_peek = 0;
  } else {
    p->tok = lex_next(&p->lx, mode);
  }
  return p->tok.kind == T_ERROR ? deco_ctx_status(p->ctx) : DECO_OK;
}

const token *p_peek(parser *p) {
  if (!p->has_peek) {
    p->peek = lex_next(&p->lx, LEX_NORMAL);
    p->has_peek = 1;
  }
  return &p->peek;
}

int p_expected(parser *p, const char *what) {
  char d[64];
  tok_describe(&p->tok, d, sizeof d);
  return DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                       "expected %s, found %s", what, d);
}

int p_close(parser *p, const token *open, int kind, const char *what, int mode) {
  if (p->tok.kind == kind)
    return p_advance(p, mode);
  char d[64];
  char o = open->kind == T_LPAREN ? '(' : '[';
  tok_describe(&p->tok, d, sizeof d);
  int rc = DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                         "expected %s to close '%c', found %s", what, o, d);
  deco_ctx_note(p->ctx, p_loc(p, open->line, open->col), "'%c' opened here", o);
  return rc;
}

node *p_node(parser *p, int kind, int line, int col) {
  node *n = arena_alloc(&p->t->mem, sizeof *n);
  if (!n)
    return NULL;
  n->kind = kind;
  n->line = line;
  n->col = col;
  return n;
}

static int is_word(const token *t, const char *w) {
  return t->kind == T_NAME && span_eq(t->text, w);
}

/* Consumes a token of the given kind, or raises "expected WHAT". */
static int expect(parser *p, int kind, const char *what, int mode) {
  if (p->tok.kind != kind)
    return p_expected(p, what);
  return p_advance(p, mode);
}

/* Consumes the keyword NAME w followed by '='. */
static int expect_kw(parser *p, const char *w, const char *what) {
  if (!is_word(&p->tok, w))
    return p_expected(p, what);
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  char msg[64];
  snprintf(msg, sizeof msg, "'=' after '%s'", w);
  return expect(p, T_EQ, msg, LEX_NORMAL);
}

static int need(parser *p, const void *x) {
  return x ? DECO_OK : deco_ctx_status(p->ctx);
}

/* ---- Statements ---- */

/* decl = NAME - "s" ;  (the let/input/block name) */
static int decl(parser *p, stmt *s, const char *what) {
  if (p->tok.kind != T_NAME) {
    char msg[64];
    snprintf(msg, sizeof msg, "a name after '%s'", what);
    return p_expected(p, msg);
  }
  if (span_eq(p->tok.text, "s"))
    return DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                         "'s' is the Laplace variable and cannot be declared");
  s->name = p->tok.text;
  s->nline = p->tok.line;
  s->ncol = p->tok.col;
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  return expect(p, T_EQ, "'=' after the name", LEX_NORMAL);
}

static const struct {
  const char *name;
  int kind, min, max;
  const char *sig;
} sources[] = {
    {"step", SRC_STEP, 1, 2, "step takes 1 or 2 arguments (amp[, t0])"},
    {"ramp", SRC_RAMP, 1, 2, "ramp takes 1 or 2 arguments (slope[, t0])"},
    {"sine", SRC_SINE, 2, 3, "sine takes 2 or 3 arguments (amp, freq_hz[, phase_rad])"},
    {"pulse", SRC_PULSE, 3, 3, "pulse takes 3 arguments (amp, t0, width)"},
    {"table", SRC_TABLE, 0, 0, NULL},
    {"impulse", SRC_IMPULSE, 1, 2, "impulse takes 1 or 2 arguments (amp[, t0])"},
};
#define NSOURCES (sizeof sources / sizeof sources[0])

/* The table( STRING [ "," "column" "=" STRING ] ) part of source, after "(". */
static int table_args(parser *p, stmt *s, const token *open) {
  if (p->tok.kind != T_STRING)
    return p_expected(p, "a file name string");
  s->file = p->tok.text;
  s->fline = p->tok.line;
  s->fcol = p->tok.col;
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  if (p->tok.kind == T_COMMA) {
    if (p_advance(p, LEX_NORMAL))
      return deco_ctx_status(p->ctx);
    if (expect_kw(p, "column", "'column =' after the file name"))
      return deco_ctx_status(p->ctx);
    if (p->tok.kind != T_STRING)
      return p_expected(p, "a column name string");
    s->column = p->tok.text;
    s->has_column = 1;
    s->cline = p->tok.line;
    s->ccol = p->tok.col;
    if (p_advance(p, LEX_NORMAL))
      return deco_ctx_status(p->ctx);
    return p_close(p, open, T_RPAREN, "')'", LEX_NORMAL);
  }
  return p_close(p, open, T_RPAREN, "',' or ')'", LEX_NORMAL);
}

/* source = ( "step" | "ramp" | "impulse" ) "(" cexpr [ "," cexpr ] ")"
 *        | "sine" "(" cexpr "," cexpr [ "," cexpr ] ")"
 *        | "pulse" "(" cexpr "," cexpr "," cexpr ")"
 *        | "table" "(" STRING [ "," "column" "=" STRING ] ")" ; */
static int source(parser *p, stmt *s) {
  size_t i = 0;
  if (p->tok.kind == T_NAME)
    while (i < NSOURCES && !span_eq(p->tok.text, sources[i].name))
      i++;
  if (p->tok.kind != T_NAME || i == NSOURCES)
    return p_expected(p, "a signal (step, ramp, sine, pulse, impulse or table)");
  s->sub = sources[i].kind;
  s->sline = p->tok.line;
  s->scol = p->tok.col;
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  token open = p->tok;
  if (expect(p, T_LPAREN, "'(' after the signal name", LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  if (s->sub == SRC_TABLE)
    return table_args(p, s, &open);
  for (;;) {
    if (s->nargs == sources[i].max)
      return DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col), "%s",
                           sources[i].sig);
    node *e = parse_expr(p);
    if (!e)
      return deco_ctx_status(p->ctx);
    s->arg[s->nargs++] = e;
    if (p->tok.kind != T_COMMA)
      break;
    if (p_advance(p, LEX_NORMAL))
      return deco_ctx_status(p->ctx);
  }
  if (p->tok.kind == T_RPAREN && s->nargs < sources[i].min)
    return DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col), "%s",
                         sources[i].sig);
  return p_close(p, &open, T_RPAREN, s->nargs < sources[i].max ? "',' or ')'" : "')'", LEX_NORMAL);
}

static const char *const kw_names[KW_N] = {"zeros", "poles", "gain", "A",  "B", "C",
                                           "D",     "x0",    "in",   "y0"};

/* "in" "=" sig, closing a tf or gain call. */
static int in_arg(parser *p, stmt *s, const char *after) {
  char msg[96];
  snprintf(msg, sizeof msg, "',' and 'in = SIGNAL' after %s", after);
  if (p->tok.kind != T_COMMA)
    return p_expected(p, msg);
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  kwarg *k = &s->kw[KW_IN];
  k->line = p->tok.line;
  k->col = p->tok.col;
  if (expect_kw(p, "in", "'in = SIGNAL'"))
    return deco_ctx_status(p->ctx);
  if (p->tok.kind == T_LBRACK)
    return DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                         "this block takes one input signal; a list of signals is for ss");
  k->given = 1;
  k->val = parse_sig(p, LEX_NORMAL);
  return need(p, k->val);
}

/* Looks up a keyword argument among the allowed ones; -1 when not there. */
static int kw_lookup(const token *t, const int *allowed, int n) {
  for (int i = 0; i < n; i++)
    if (t->kind == T_NAME && span_eq(t->text, kw_names[allowed[i]]))
      return allowed[i];
  return -1;
}

/* mval = matrix | cexpr ;  sarg's ( mval | "mtx" "(" STRING ")" ) when mtx_ok. */
static int mval(parser *p, kwarg *k, int mtx_ok) {
  if (p->tok.kind == T_LBRACK) {
    k->val = parse_matrix(p);
    return need(p, k->val);
  }
  if (mtx_ok && is_word(&p->tok, "mtx")) {
    const token *n = p_peek(p);
    if (n->kind == T_ERROR)
      return deco_ctx_status(p->ctx);
    if (n->kind == T_LPAREN) {
      k->is_mtx = 1;
      if (p_advance(p, LEX_NORMAL))
        return deco_ctx_status(p->ctx);
      token open = p->tok;
      if (p_advance(p, LEX_NORMAL))
        return deco_ctx_status(p->ctx);
      if (p->tok.kind != T_STRING)
        return p_expected(p, "a file name string in mtx(...)");
      k->file = p->tok.text;
      k->fline = p->tok.line;
      k->fcol = p->tok.col;
      if (p_advance(p, LEX_NORMAL))
        return deco_ctx_status(p->ctx);
      return p_close(p, &open, T_RPAREN, "')'", LEX_NORMAL);
    }
  }
  k->val = parse_expr(p);
  return need(p, k->val);
}

/* zarg = ( "zeros" | "poles" ) "=" mval | "gain" "=" cexpr | "in" "=" sig ;
 * sarg = ( "A" | "B" | "C" | "D" | "x0" ) "=" ( mval | "mtx" "(" STRING ")" )
 *      | "in" "=" ( sig | siglist ) ;
 * (one function for both: the allowed keys differ, the shape is the same) */
static int kwarg_rule(parser *p, stmt *s, const int *allowed, int n, const char *what) {
  int key = kw_lookup(&p->tok, allowed, n);
  if (key < 0)
    return p_expected(p, what);
  kwarg *k = &s->kw[key];
  if (k->given) {
    int rc = DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                           "'%s' is given twice", kw_names[key]);
    deco_ctx_note(p->ctx, p_loc(p, k->line, k->col), "'%s' was first given here", kw_names[key]);
    return rc;
  }
  k->given = 1;
  k->line = p->tok.line;
  k->col = p->tok.col;
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  char msg[64];
  snprintf(msg, sizeof msg, "'=' after '%s'", kw_names[key]);
  if (expect(p, T_EQ, msg, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  if (key == KW_IN) {
    if (p->tok.kind == T_LBRACK && s->sub == BLK_SS)
      k->val = parse_siglist(p);
    else if (p->tok.kind == T_LBRACK)
      return DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                           "zpk takes one input signal; a list of signals is for ss");
    else
      k->val = parse_sig(p, LEX_NORMAL);
    return need(p, k->val);
  }
  if (key == KW_GAIN) {
    k->val = parse_expr(p);
    return need(p, k->val);
  }
  return mval(p, k, s->sub == BLK_SS);
}

/* The keyword list of zpk or ss, after "(", through ")", then the check that
 * every required keyword came. */
static int kwargs(parser *p, stmt *s, const token *open, const int *allowed, int n, int nreq,
                  const char *what) {
  for (;;) {
    if (kwarg_rule(p, s, allowed, n, what))
      return deco_ctx_status(p->ctx);
    if (p->tok.kind != T_COMMA)
      break;
    if (p_advance(p, LEX_NORMAL))
      return deco_ctx_status(p->ctx);
  }
  if (p_close(p, open, T_RPAREN, "',' or ')'", LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  for (int i = 0; i < nreq; i++)
    if (!s->kw[allowed[i]].given)
      return DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, s->sline, s->scol),
                           "%s is missing '%s ='", s->sub == BLK_ZPK ? "zpk" : "ss",
                           kw_names[allowed[i]]);
  return DECO_OK;
}

static const struct {
  const char *name;
  int kind;
} blocks[] = {
    {"tf", BLK_TF}, {"gain", BLK_GAIN}, {"sum", BLK_SUM}, {"zpk", BLK_ZPK}, {"ss", BLK_SS}};
#define NBLOCKS (sizeof blocks / sizeof blocks[0])

/* blockdef = ( "tf" "(" expr | "gain" "(" cexpr ) "," "in" "=" sig ")"
 *          | "sum" "(" expr ")"
 *          | "zpk" "(" zarg { "," zarg } ")"
 *          | "ss" "(" sarg { "," sarg } ")" ; */
static int blockdef(parser *p, stmt *s) {
  static const int zkeys[] = {KW_ZEROS, KW_POLES, KW_GAIN, KW_IN, KW_Y0};
  static const int skeys[] = {KW_A, KW_B, KW_C, KW_IN, KW_D, KW_X0};
  static const int ckeys[] = {KW_IN, KW_X0};
  size_t i = 0;
  if (p->tok.kind == T_NAME)
    while (i < NBLOCKS && !span_eq(p->tok.text, blocks[i].name))
      i++;
  if (p->tok.kind != T_NAME || i == NBLOCKS)
    return p_expected(p, "a block (tf, zpk, ss, gain or sum)");
  s->sub = blocks[i].kind;
  s->sline = p->tok.line;
  s->scol = p->tok.col;
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  token open = p->tok;
  if (expect(p, T_LPAREN, "'(' after the block type", LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  switch (s->sub) {
  case BLK_ZPK:
    return kwargs(p, s, &open, zkeys, 5, 4, "'zeros =', 'poles =', 'gain =', 'in =' or 'y0 ='");
  case BLK_SS: {
    /* ss(CALL, in = ..., x0 = ...): a composition of blocks and lets. */
    int is;
    s->arg[0] = parse_call_if(p, &is);
    if (!is)
      return kwargs(p, s, &open, skeys, 6, 4, "'A =', 'B =', 'C =', 'D =', 'x0 =' or 'in ='");
    if (!s->arg[0])
      return deco_ctx_status(p->ctx);
    s->nargs = 1;
    if (p->tok.kind != T_COMMA)
      return p_expected(p, "',' and 'in = SIGNAL' after the composition");
    if (p_advance(p, LEX_NORMAL))
      return deco_ctx_status(p->ctx);
    return kwargs(p, s, &open, ckeys, 2, 1, "'in =' or 'x0 ='");
  }
  default:
    break;
  }
  s->arg[0] = parse_expr(p);
  if (!s->arg[0])
    return deco_ctx_status(p->ctx);
  s->nargs = 1;
  if (s->sub == BLK_TF && in_arg(p, s, "the transfer function"))
    return deco_ctx_status(p->ctx);
  if (s->sub == BLK_TF && p->tok.kind == T_COMMA) {
    static const int tkeys[] = {KW_Y0};
    if (p_advance(p, LEX_NORMAL))
      return deco_ctx_status(p->ctx);
    return kwargs(p, s, &open, tkeys, 1, 0, "'y0 ='");
  }
  if (s->sub == BLK_GAIN && in_arg(p, s, "the gain"))
    return deco_ctx_status(p->ctx);
  return p_close(p, &open, T_RPAREN, "')'", LEX_NORMAL);
}

static const struct {
  const char *name;
  int key, is_word;
} keys[] = {
    {"t_end", DECO_KEY_T_END, 0},
    {"h", DECO_KEY_H, 0},
    {"method", DECO_KEY_METHOD, 1},
    {"dt_out", DECO_KEY_DT_OUT, 0},
    {"precision", DECO_KEY_PRECISION, 1},
    {"coupling", DECO_KEY_COUPLING, 1},
    {"coupling_step", DECO_KEY_COUPLING_STEP, 0},
    {"reference", DECO_KEY_REFERENCE, 1},
    {"target", DECO_KEY_TARGET, 0},
    {"rtol", DECO_KEY_RTOL, 0},
    {"atol", DECO_KEY_ATOL, 0},
};
#define NKEYS (sizeof keys / sizeof keys[0])

/* setting = ( "method" | "precision" | "coupling" | "reference" ) "=" ( WORD | STRING )
 *         | ( "t_end" | "h" | "dt_out" | "coupling_step" | "target" | "rtol" | "atol" ) "=" cexpr ;
 */
static int setting_rule(parser *p, setting *st) {
  size_t i = 0;
  if (p->tok.kind != T_NAME)
    return p_expected(p, "a simulate key");
  while (i < NKEYS && !span_eq(p->tok.text, keys[i].name))
    i++;
  if (i == NKEYS) {
    char d[64];
    tok_describe(&p->tok, d, sizeof d);
    return DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                         "unknown simulate key %s (expected t_end, h, method, dt_out, precision, "
                         "coupling, coupling_step, reference, target, rtol or atol)",
                         d);
  }
  st->key = keys[i].key;
  st->line = p->tok.line;
  st->col = p->tok.col;
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  char msg[64];
  snprintf(msg, sizeof msg, "'=' after '%s'", keys[i].name);
  if (expect(p, T_EQ, msg, keys[i].is_word ? LEX_WORD : LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  st->vline = p->tok.line;
  st->vcol = p->tok.col;
  if (!keys[i].is_word) {
    st->val = parse_expr(p);
    return need(p, st->val);
  }
  if (p->tok.kind != T_WORD && p->tok.kind != T_STRING) {
    snprintf(msg, sizeof msg, "a word or a quoted string after '%s ='", keys[i].name);
    return p_expected(p, msg);
  }
  st->word = p->tok.text;
  return p_advance(p, LEX_NORMAL);
}

/* "simulate" setting { "," setting } */
static int simulate(parser *p, stmt *s) {
  setting **tail = &s->settings;
  for (;;) {
    setting *st = arena_alloc(&p->t->mem, sizeof *st);
    if (!st)
      return deco_ctx_status(p->ctx);
    if (setting_rule(p, st))
      return deco_ctx_status(p->ctx);
    *tail = st;
    tail = &st->next;
    if (p->tok.kind != T_COMMA)
      return DECO_OK;
    if (p_advance(p, LEX_NORMAL))
      return deco_ctx_status(p->ctx);
  }
}

/* "output" NAME "=" sig [ "[" UNIT_TEXT "]" ] */
static int output(parser *p, stmt *s) {
  if (p->tok.kind != T_NAME)
    return p_expected(p, "an output name after 'output'");
  s->name = p->tok.text;
  s->nline = p->tok.line;
  s->ncol = p->tok.col;
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  if (expect(p, T_EQ, "'=' after the output name", LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  s->arg[0] = parse_sig(p, LEX_UNIT);
  if (!s->arg[0])
    return deco_ctx_status(p->ctx);
  if (p->tok.kind != T_UNIT)
    return DECO_OK;
  s->unit = p->tok.text;
  s->has_unit = 1;
  return p_advance(p, LEX_NORMAL);
}

/* "decompose" NAME "into" INT   (INT >= 1) */
static int decompose(parser *p, stmt *s) {
  if (p->tok.kind != T_NAME)
    return p_expected(p, "a block name after 'decompose'");
  s->name = p->tok.text;
  s->nline = p->tok.line;
  s->ncol = p->tok.col;
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  if (!is_word(&p->tok, "into"))
    return p_expected(p, "'into' after the block name");
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  if (p->tok.kind != T_NUMBER || !p->tok.is_int)
    return p_expected(p, "a whole number of parts after 'into'");
  if (p->tok.ival < 1)
    return DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                         "the number of parts must be at least 1");
  if (p->tok.ival > INT_MAX / 2 || p->tok.ival >= INT_SAT)
    return DECO_RAISE_AT(p->ctx, DECO_ELIMIT, p_loc(p, p->tok.line, p->tok.col),
                         "the number of parts %.*s is too large", (int)p->tok.text.n,
                         p->tok.text.p);
  s->nparts = p->tok.ival;
  s->pline = p->tok.line;
  s->pcol = p->tok.col;
  return p_advance(p, LEX_NORMAL);
}

/* stmt = "let" decl "=" expr | "input" decl "=" source | "block" decl "=" blockdef
 *      | "output" NAME "=" sig [ "[" UNIT_TEXT "]" ] | "decompose" NAME "into" INT
 *      | "simulate" setting { "," setting } ; */
static int statement(parser *p, stmt *s) {
  static const char *const words[] = {"let", "input", "block", "output", "decompose", "simulate"};
  int kind = 0;
  for (int i = 0; i < 6 && p->tok.kind == T_NAME; i++)
    if (span_eq(p->tok.text, words[i]))
      kind = i + 1;
  if (!kind)
    return p_expected(p, "a statement (let, input, block, output, decompose or simulate)");
  s->kind = kind;
  s->line = p->tok.line;
  s->col = p->tok.col;
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  switch (kind) {
  case S_LET:
    if (decl(p, s, "let"))
      return deco_ctx_status(p->ctx);
    s->arg[0] = parse_expr(p);
    s->nargs = 1;
    return need(p, s->arg[0]);
  case S_INPUT:
    if (decl(p, s, "input"))
      return deco_ctx_status(p->ctx);
    return source(p, s);
  case S_BLOCK:
    if (decl(p, s, "block"))
      return deco_ctx_status(p->ctx);
    return blockdef(p, s);
  case S_OUTPUT:
    return output(p, s);
  case S_DECOMPOSE:
    return decompose(p, s);
  default:
    return simulate(p, s);
  }
}

/* What may follow a statement: a line end or the end of the file. */
static int statement_end(parser *p) {
  int k = p->tok.kind;
  if (k == T_NL)
    return p_advance(p, LEX_NORMAL);
  if (k == T_EOF)
    return DECO_OK;
  if (k == T_RPAREN || k == T_RBRACK)
    return DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col), "unmatched '%c'",
                         k == T_RPAREN ? ')' : ']');
  return p_expected(p, "end of line after the statement");
}

/* model = { [ stmt ] NL } [ stmt ] EOF ; */
static int model(parser *p) {
  stmt **tail = &p->t->first;
  if (p_advance(p, LEX_NORMAL))
    return deco_ctx_status(p->ctx);
  for (;;) {
    if (p->tok.kind == T_EOF)
      return DECO_OK;
    if (p->tok.kind == T_NL) {
      if (p_advance(p, LEX_NORMAL))
        return deco_ctx_status(p->ctx);
      continue;
    }
    stmt *s = arena_alloc(&p->t->mem, sizeof *s);
    if (!s)
      return deco_ctx_status(p->ctx);
    if (statement(p, s))
      return deco_ctx_status(p->ctx);
    *tail = s;
    tail = &s->next;
    p->t->nstmts++;
    if (statement_end(p))
      return deco_ctx_status(p->ctx);
  }
}

int parse_model(deco_ctx *ctx, const char *path, const char *buf, size_t len, ast *t) {
  parser p;
  memset(&p, 0, sizeof p);
  memset(t, 0, sizeof *t);
  arena_init(&t->mem, ctx);
  p.ctx = ctx;
  p.path = path;
  p.t = t;
  if (len > (size_t)INT_MAX)
    return DECO_RAISE_AT(ctx, DECO_ELIMIT, p_loc(&p, 0, 0),
                         "model text is too large (more than %d bytes)", INT_MAX);
  lex_init(&p.lx, ctx, path, buf, len);
  int rc = model(&p);
  lex_free(&p.lx);
  return rc;
}

int deco_lang_check_syntax(deco_ctx *ctx, const char *path, const char *buf, size_t len) {
  ast t;
  int rc = parse_model(ctx, path, buf, len, &t);
  ast_free(&t);
  return rc;
}
