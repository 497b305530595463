/* The expression, matrix and signal rules of the parser (GRAMMAR.md), one
 * function per rule, each with its rule as the first comment.
 *
 * Chains are loops, not recursion: a `+` chain, a `*` chain, a run of
 * juxtaposed factors and a run of signs each become one flat node with a
 * list of operands, so that a 1 MB line of `1 + 1 + ...` parses in linear
 * time and stack depth is bounded by the bracket nesting limit (the lexer
 * refuses a 257th open bracket).  The one place the recursion nests is a
 * bracket: primary -> "(" expr ")" and the matrix rules. */
#include "decosim/poly.h"
#include "lang_impl.h"

#include <stdio.h>
#include <string.h>

/* Appends n to a list whose last `next` field is *tail. */
static void append(node ***tail, node *n) {
  **tail = n;
  *tail = &n->next;
}

static int starts_operand(int kind) {
  return kind == T_NUMBER || kind == T_IMAG || kind == T_NAME || kind == T_LPAREN;
}

static int ends_row(int kind) {
  return kind == T_ROW || kind == T_SEMI || kind == T_RBRACK;
}

/* Raises "missing operator before X" (an operand touching the last one). */
static node *missing_operator(parser *p, const char *what) {
  char d[64];
  tok_describe(&p->tok, d, sizeof d);
  DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col), "missing %s before %s",
                what, d);
  return NULL;
}

static node *sign_ends_row(parser *p, int line, int col, int op) {
  DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, line, col), "a '%c' cannot end a matrix row", op);
  return NULL;
}

/* ---- Signals ---- */

/* sig = NAME [ "." "y" "[" INT "]" ] ;  (NAME <> "s"; no ws inside ".y[", INT >= 1) */
node *parse_sig(parser *p, int mode) {
  if (p->tok.kind != T_NAME) {
    p_expected(p, "a signal name");
    return NULL;
  }
  if (span_eq(p->tok.text, "s")) {
    DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                  "'s' is the Laplace variable, not a signal");
    return NULL;
  }
  node *n = p_node(p, N_NAME, p->tok.line, p->tok.col);
  if (!n)
    return NULL;
  n->name = p->tok.text;
  if (p_advance(p, mode))
    return NULL;
  if (p->tok.kind != T_DOT)
    return n;
  const char *form = "a block output is written NAME.y[k], without spaces";
  if (p->tok.ws_before)
    goto spaced;
  if (p_advance(p, LEX_NORMAL))
    return NULL;
  if (p->tok.kind != T_NAME || !span_eq(p->tok.text, "y")) {
    p_expected(p, "'y[k]' after '.' (a block output is written NAME.y[k])");
    return NULL;
  }
  if (p->tok.ws_before)
    goto spaced;
  if (p_advance(p, LEX_NORMAL))
    return NULL;
  if (p->tok.kind != T_LBRACK) {
    p_expected(p, "'[' after '.y' (a block output is written NAME.y[k])");
    return NULL;
  }
  if (p->tok.ws_before)
    goto spaced;
  token open = p->tok;
  if (p_advance(p, LEX_NORMAL))
    return NULL;
  if (p->tok.kind != T_NUMBER || !p->tok.is_int) {
    p_expected(p, "an output number in 'y[k]'");
    return NULL;
  }
  if (p->tok.ival < 1) {
    DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                  "output numbers start at 1: the first output is y[1]");
    return NULL;
  }
  n->ival = p->tok.ival;
  n->port = p->tok.text;
  if (p_advance(p, LEX_NORMAL))
    return NULL;
  if (p_close(p, &open, T_RBRACK, "']'", mode))
    return NULL;
  return n;
spaced:
  DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col), "unexpected space: %s",
                form);
  return NULL;
}

/* sigrow = sig { sep sig } [ "," ] ;  sep = "," | GAP ; */
static node *sigrow(parser *p) {
  node *row = p_node(p, N_ROW, p->tok.line, p->tok.col);
  if (!row)
    return NULL;
  node **tail = &row->kids;
  for (;;) {
    node *s = parse_sig(p, LEX_NORMAL);
    if (!s)
      return NULL;
    append(&tail, s);
    row->ival++;
    if (p->tok.kind == T_COMMA) {
      if (p_advance(p, LEX_NORMAL))
        return NULL;
      if (ends_row(p->tok.kind))
        return row;
      continue;
    }
    if (p->tok.kind == T_NAME && p->tok.ws_before)
      continue;
    if (p->tok.kind == T_NAME)
      return missing_operator(p, "',' or a space");
    return row;
  }
}

/* siglist = "[" [ sigrow ] { ( ";" | ROW ) [ sigrow ] } "]" ; */
node *parse_siglist(parser *p) {
  token open = p->tok;
  node *m = p_node(p, N_MATRIX, open.line, open.col);
  if (!m)
    return NULL;
  node **tail = &m->kids;
  if (p_advance(p, LEX_NORMAL))
    return NULL;
  for (;;) {
    if (p->tok.kind == T_RBRACK)
      break;
    if (p->tok.kind == T_SEMI || p->tok.kind == T_ROW) {
      if (p_advance(p, LEX_NORMAL))
        return NULL;
      continue;
    }
    if (p->tok.kind != T_NAME)
      break;
    node *r = sigrow(p);
    if (!r)
      return NULL;
    append(&tail, r);
    m->ival++;
  }
  if (p_close(p, &open, T_RBRACK, "']'", LEX_NORMAL))
    return NULL;
  return m;
}

/* ---- Expressions: the innermost open bracket is "(" or none ---- */

static node *primary(parser *p);

/* power = primary [ "^" INT ] ;  (INT 0..1000; "^" after "^ INT" is an error) */
static node *power(parser *p) {
  node *base = primary(p);
  if (!base || p->tok.kind != T_CARET)
    return base;
  if (p_advance(p, LEX_NORMAL))
    return NULL;
  if (p->tok.kind != T_NUMBER || !p->tok.is_int || p->tok.ival > DECO_POLY_MAX_DEGREE) {
    DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                  "transfer function exponent must be an integer literal 0..%d",
                  DECO_POLY_MAX_DEGREE);
    return NULL;
  }
  node *n = p_node(p, N_POW, base->line, base->col);
  if (!n)
    return NULL;
  n->kids = base;
  n->ival = p->tok.ival;
  if (p_advance(p, LEX_NORMAL))
    return NULL;
  if (p->tok.kind == T_CARET) {
    DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                  "an exponent cannot be raised again: write (x^a)^b");
    return NULL;
  }
  return n;
}

static const char *const fn_words[] = {NULL, "feedback", "series", "parallel", "minreal",
                                       "delay"};

int fn_word(span name) {
  for (int i = FN_FEEDBACK; i <= FN_DELAY; i++)
    if (span_eq(name, fn_words[i]))
      return i;
  return 0;
}

const char *fn_name(int fn) {
  return fn >= FN_FEEDBACK && fn <= FN_DELAY ? fn_words[fn] : "?";
}

/* call = FNWORD "(" arg { "," arg } ")" ;  arg = NAME "=" expr | expr ;
 * (FNWORD directly followed by "(": the caller has checked.  Which
 * arguments and keys a function takes is the evaluator's business, where
 * the messages can name the function's form.) */
static node *call(parser *p, int fn) {
  node *n = p_node(p, N_CALL, p->tok.line, p->tok.col);
  if (!n)
    return NULL;
  n->name = p->tok.text;
  n->ival = fn;
  if (p_advance(p, LEX_NORMAL))
    return NULL;
  token open = p->tok;
  if (p_advance(p, LEX_NORMAL))
    return NULL;
  node **tail = &n->kids;
  for (;;) {
    node *a;
    if (p->tok.kind == T_NAME) {
      const token *nx = p_peek(p);
      if (nx->kind == T_ERROR)
        return NULL;
      if (nx->kind == T_EQ) {
        a = p_node(p, N_KWARG, p->tok.line, p->tok.col);
        if (!a)
          return NULL;
        a->name = p->tok.text;
        if (p_advance(p, LEX_NORMAL) || p_advance(p, LEX_NORMAL))
          return NULL;
        if (!(a->kids = parse_expr(p)))
          return NULL;
        append(&tail, a);
        goto next;
      }
    }
    if (p->tok.kind == T_RPAREN || p->tok.kind == T_COMMA) {
      p_expected(p, "an argument");
      return NULL;
    }
    if (!(a = parse_expr(p)))
      return NULL;
    append(&tail, a);
  next:
    if (p->tok.kind != T_COMMA)
      break;
    if (p_advance(p, LEX_NORMAL))
      return NULL;
  }
  if (p_close(p, &open, T_RPAREN, "',' or ')'", LEX_NORMAL))
    return NULL;
  return n;
}

/* A function word directly followed by "(" (no space between): a call. */
static int is_call(parser *p, int *fn) {
  *fn = p->tok.kind == T_NAME ? fn_word(p->tok.text) : 0;
  if (!*fn)
    return 0;
  const token *nx = p_peek(p);
  return nx->kind == T_LPAREN && !nx->ws_before;
}

node *parse_call_if(parser *p, int *is) {
  int fn;
  *is = is_call(p, &fn);
  return *is ? call(p, fn) : NULL;
}

/* primary = NUMBER | IMAG | "s" | call | sig | "(" expr ")" ; */
static node *primary(parser *p) {
  token t = p->tok;
  node *n;
  int fn;
  if (t.kind == T_NAME && is_call(p, &fn))
    return call(p, fn);
  switch (t.kind) {
  case T_NUMBER:
  case T_IMAG:
    n = p_node(p, t.kind == T_NUMBER ? N_NUM : N_IMAG, t.line, t.col);
    if (!n)
      return NULL;
    n->num = t.num;
    return p_advance(p, LEX_NORMAL) ? NULL : n;
  case T_NAME:
    if (!span_eq(t.text, "s"))
      return parse_sig(p, LEX_NORMAL);
    n = p_node(p, N_S, t.line, t.col);
    return !n || p_advance(p, LEX_NORMAL) ? NULL : n;
  case T_LPAREN: {
    /* A function word then a space then "(" is a name times a bracket; if
     * the bracket then fails on a ',', say how a call is written. */
    node *word = p->spaced_fn;
    p->spaced_fn = NULL;
    if (p_advance(p, LEX_NORMAL))
      return NULL;
    n = parse_expr(p);
    if (!n)
      return NULL;
    if (p->tok.kind == T_COMMA && word) {
      p_close(p, &t, T_RPAREN, "')'", LEX_NORMAL);
      deco_ctx_note(p->ctx, p_loc(p, word->line, word->col),
                    "'%.*s (' with a space is a name times a bracket; a call is written "
                    "%.*s(...), with no space before '('",
                    (int)word->name.n, word->name.p, (int)word->name.n, word->name.p);
      return NULL;
    }
    if (p_close(p, &t, T_RPAREN, "')'", LEX_NORMAL))
      return NULL;
    /* A parenthesised expression starts at its '(' (errors point there). */
    n->line = t.line;
    n->col = t.col;
    return n;
  }
  default:
    p_expected(p, "a number, a name or '('");
    return NULL;
  }
}

/* implicit = power { power } ;  (the next power starts with NAME, "s" or "(",
 * never a NUMBER or IMAG: "2 3" and "s 2" are errors) */
static node *implicit(parser *p) {
  node *first = power(p);
  if (!first)
    return NULL;
  node *list = NULL, **tail = NULL, *prev = first;
  for (;;) {
    if (p->tok.kind == T_NUMBER || p->tok.kind == T_IMAG)
      return missing_operator(p, "operator");
    if (p->tok.kind != T_NAME && p->tok.kind != T_LPAREN)
      return list ? list : first;
    if (!list) {
      list = p_node(p, N_IMPL, first->line, first->col);
      if (!list)
        return NULL;
      tail = &list->kids;
      append(&tail, first);
    }
    if (prev->kind == N_NAME && !prev->ival && fn_word(prev->name) && p->tok.kind == T_LPAREN)
      p->spaced_fn = prev;
    node *f = power(p);
    p->spaced_fn = NULL;
    if (!f)
      return NULL;
    append(&tail, f);
    prev = f;
  }
}

/* unary = { "+" | "-" } implicit ;  (-s^2 = -(s^2); a run of signs is a loop) */
static node *unary(parser *p) {
  int neg = 0, line = p->tok.line, col = p->tok.col;
  while (p->tok.kind == T_PLUS || p->tok.kind == T_MINUS) {
    neg ^= p->tok.kind == T_MINUS;
    if (p_advance(p, LEX_NORMAL))
      return NULL;
  }
  node *x = implicit(p);
  if (!x || !neg)
    return x;
  node *n = p_node(p, N_NEG, line, col);
  if (!n)
    return NULL;
  n->kids = x;
  return n;
}

/* A left-associative chain of operands joined by two operators: term (by
 * '*' and '/' over unary), mterm (the same over munary) and expr ('+' and '-'
 * over term) differ only in their operand and operators.  A chain is one
 * node with the operands as children, each marked with the operator before
 * it (the first with op_a), so a long chain is a loop, never deep recursion. */
static node *binary_chain(parser *p, node *(*operand)(parser *), int tok_a, int tok_b,
                          int kind, int op_a, int op_b) {
  node *first = operand(p);
  if (!first || (p->tok.kind != tok_a && p->tok.kind != tok_b))
    return first;
  node *n = p_node(p, kind, first->line, first->col);
  if (!n)
    return NULL;
  node **tail = &n->kids;
  first->op = op_a;
  append(&tail, first);
  while (p->tok.kind == tok_a || p->tok.kind == tok_b) {
    int op = p->tok.kind == tok_a ? op_a : op_b;
    if (p_advance(p, LEX_NORMAL))
      return NULL;
    node *f = operand(p);
    if (!f)
      return NULL;
    f->op = op;
    append(&tail, f);
  }
  return n;
}

/* term = unary { ( "*" | "/" ) unary } ;  (left-associative) */
static node *term(parser *p) {
  return binary_chain(p, unary, T_STAR, T_SLASH, N_PROD, '*', '/');
}

/* expr = term { ( "+" | "-" ) term } ;  (+/- after a complete operand: binary) */
node *parse_expr(parser *p) {
  return binary_chain(p, term, T_PLUS, T_MINUS, N_SUM, '+', '-');
}

/* ---- Matrices: the innermost open bracket is "[" ---- */

/* munary = { "+" | "-" } power ;  ("(" expr ")" in power gives back expression rules) */
static node *munary(parser *p) {
  int neg = 0, line = p->tok.line, col = p->tok.col;
  while (p->tok.kind == T_PLUS || p->tok.kind == T_MINUS) {
    int op = p->tok.kind == T_PLUS ? '+' : '-';
    int l = p->tok.line, c = p->tok.col;
    neg ^= op == '-';
    if (p_advance(p, LEX_NORMAL))
      return NULL;
    if (ends_row(p->tok.kind))
      return sign_ends_row(p, l, c, op);
  }
  node *x = power(p);
  if (!x || !neg)
    return x;
  node *n = p_node(p, N_NEG, line, col);
  if (!n)
    return NULL;
  n->kids = x;
  return n;
}

/* mterm = munary { ( "*" | "/" ) munary } ; */
static node *mterm(parser *p) {
  return binary_chain(p, munary, T_STAR, T_SLASH, N_PROD, '*', '/');
}

/* A '+' or '-' after a complete operand at the top level of '[' is a GAP (a
 * new element) when it has whitespace before and none after: [1 -2]. */
static int is_gap_sign(const token *t) {
  return (t->kind == T_PLUS || t->kind == T_MINUS) && t->ws_before && !t->ws_after;
}

/* melem = mterm { BIN_PM mterm } ;  (no implicit multiplication) */
static node *melem(parser *p) {
  node *first = mterm(p);
  if (!first || (p->tok.kind != T_PLUS && p->tok.kind != T_MINUS) || is_gap_sign(&p->tok))
    return first;
  node *n = p_node(p, N_SUM, first->line, first->col);
  if (!n)
    return NULL;
  node **tail = &n->kids;
  first->op = '+';
  append(&tail, first);
  while ((p->tok.kind == T_PLUS || p->tok.kind == T_MINUS) && !is_gap_sign(&p->tok)) {
    int op = p->tok.kind == T_PLUS ? '+' : '-';
    int l = p->tok.line, c = p->tok.col;
    if (p_advance(p, LEX_NORMAL))
      return NULL;
    if (ends_row(p->tok.kind))
      return sign_ends_row(p, l, c, op);
    node *t = mterm(p);
    if (!t)
      return NULL;
    t->op = op;
    append(&tail, t);
  }
  return n;
}

static node *missing_element(parser *p) {
  DECO_RAISE_AT(p->ctx, DECO_ESYNTAX, p_loc(p, p->tok.line, p->tok.col),
                "missing matrix element before ','");
  return NULL;
}

/* row = melem { sep melem } [ "," ] ;  sep = "," | GAP ; */
static node *row(parser *p) {
  node *r = p_node(p, N_ROW, p->tok.line, p->tok.col);
  if (!r)
    return NULL;
  node **tail = &r->kids;
  for (;;) {
    if (p->tok.kind == T_COMMA)
      return missing_element(p);
    node *e = melem(p);
    if (!e)
      return NULL;
    append(&tail, e);
    r->ival++;
    if (p->tok.kind == T_COMMA) {
      if (p_advance(p, LEX_NORMAL))
        return NULL;
      if (ends_row(p->tok.kind))
        return r;
      continue;
    }
    if (starts_operand(p->tok.kind)) {
      if (!p->tok.ws_before)
        return missing_operator(p, "operator or separator");
      continue;
    }
    if (is_gap_sign(&p->tok))
      continue;
    return r;
  }
}

/* matrix = "[" [ row ] { ( ";" | ROW ) [ row ] } "]" ;  (rows with no elements are dropped) */
node *parse_matrix(parser *p) {
  token open = p->tok;
  node *m = p_node(p, N_MATRIX, open.line, open.col);
  if (!m)
    return NULL;
  node **tail = &m->kids;
  if (p_advance(p, LEX_NORMAL))
    return NULL;
  for (;;) {
    int k = p->tok.kind;
    if (k == T_RBRACK)
      break;
    if (k == T_SEMI || k == T_ROW) {
      if (p_advance(p, LEX_NORMAL))
        return NULL;
      continue;
    }
    if (k == T_COMMA)
      return missing_element(p);
    if (!starts_operand(k) && k != T_PLUS && k != T_MINUS)
      break;
    node *r = row(p);
    if (!r)
      return NULL;
    append(&tail, r);
    m->ival++;
    if (!ends_row(p->tok.kind))
      break;
  }
  if (p_close(p, &open, T_RBRACK, "']'", LEX_NORMAL))
    return NULL;
  return m;
}
