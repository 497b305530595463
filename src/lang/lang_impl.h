/* Internals of the language module: tokens and the lexer, the syntax tree,
 * the parser's entry point, and the evaluator the builder uses.
 *
 * The tree lives in one arena: nodes, statements and lists are allocated from
 * it and freed together.  Names, strings and units are spans into the source
 * buffer (borrowed: the buffer must outlive the tree).  Lists are singly
 * linked through `next`, so a 100000-term sum is a flat list, not a
 * 100000-deep tree: every recursion over the tree is bounded by the bracket
 * nesting limit. */
#ifndef DECO_LANG_IMPL_H
#define DECO_LANG_IMPL_H

#include <stddef.h>

#include "decosim/core.h"
#include "decosim/experiment.h"
#include "decosim/lang.h"
#include "decosim/model.h"
#include "decosim/poly.h"
#include "decosim/signal.h"

/* ---- Source text ---- */

typedef struct span {
  const char *p;
  size_t n;
} span;

int span_eq(span a, const char *s);

/* ---- Tokens ---- */

enum tok_kind {
  T_ERROR = -1, /* the lexer raised an error in ctx */
  T_EOF = 0,
  T_NL,     /* a line end outside every bracket: ends a statement */
  T_ROW,    /* a line end whose innermost open bracket is '[': ends a matrix row */
  T_NAME,   /* [A-Za-z_][A-Za-z0-9_]*, at most DECO_LANG_MAX_NAME bytes */
  T_NUMBER, /* value in num; is_int when spelled with digits only */
  T_IMAG,   /* NUMBER 'j': imaginary literal, value in num */
  T_STRING, /* text is the content between the quotes */
  T_WORD,   /* only in word mode: [A-Za-z_][A-Za-z0-9_-]* */
  T_UNIT,   /* only in unit mode: the trimmed text between '[' and ']' */
  T_LPAREN,
  T_RPAREN,
  T_LBRACK,
  T_RBRACK,
  T_COMMA,
  T_SEMI,
  T_EQ,
  T_PLUS,
  T_MINUS,
  T_STAR,
  T_SLASH,
  T_CARET,
  T_DOT
};

/* What the next token may be, chosen by the parser (GRAMMAR.md's contextual
 * tokens). */
enum lex_mode {
  LEX_NORMAL = 0,
  LEX_WORD, /* after `method =` etc.: a WORD or a STRING */
  LEX_UNIT  /* after an output's signal: '[' opens raw unit text */
};

typedef struct token {
  int kind;
  int line, col;
  span text;               /* the token's bytes (STRING, UNIT: the content) */
  double num;              /* NUMBER, IMAG */
  int is_int;              /* NUMBER spelled with digits only */
  long ival;               /* its value, saturated at INT_SAT */
  unsigned char ws_before; /* whitespace or a comment right before the token */
  unsigned char ws_after;  /* the byte after it is a space, TAB, '#', line end or EOF */
} token;

/* Integer literals are saturated here (checked without overflow). */
#define INT_SAT 1000000000L

typedef struct lexer {
  deco_ctx *ctx;
  const char *path;
  const char *buf;
  size_t len, pos;
  int line;
  size_t line_start;
  int eof_line, eof_col;              /* where EOF is reported: after the last line's text */
  char brackets[DECO_LANG_MAX_DEPTH]; /* '(' or '[' for each open bracket */
  int depth;
  char *scratch; /* NUL-terminated copy of a number for strtod */
  size_t scratch_cap;
} lexer;

void lex_init(lexer *lx, deco_ctx *ctx, const char *path, const char *buf, size_t len);
void lex_free(lexer *lx);
/* The next token, lexed in the given mode.  T_ERROR when an error was raised. */
token lex_next(lexer *lx, int mode);
/* A short description of a token for messages ("'('", "end of line", "'foo'"),
 * written into out (size n). */
void tok_describe(const token *t, char *out, size_t n);

/* ---- The arena ---- */

typedef struct arena_chunk arena_chunk;
typedef struct arena {
  deco_ctx *ctx;
  arena_chunk *head;
} arena;

void arena_init(arena *a, deco_ctx *ctx);
/* Zeroed memory, or NULL with DECO_ENOMEM raised. */
void *arena_alloc(arena *a, size_t size);
void arena_free(arena *a);

/* ---- The syntax tree ---- */

enum node_kind {
  N_NUM,    /* num */
  N_IMAG,   /* num is the imaginary part */
  N_S,      /* the Laplace variable */
  N_NAME,   /* name, with port k >= 1 when written NAME.y[k] (0: none) */
  N_SUM,    /* kids, each with op '+' or '-' */
  N_PROD,   /* kids, each with op '*' or '/' (the first '*') */
  N_IMPL,   /* kids multiplied by juxtaposition */
  N_NEG,    /* -kids */
  N_POW,    /* kids ^ ival */
  N_MATRIX, /* kids are N_ROW nodes (rows with no elements are dropped) */
  N_ROW,    /* kids are the elements */
  N_CALL,   /* a block-algebra function: ival is enum fn_kind, name its word, kids the
             * arguments (expressions, and N_KWARG for `key = value`) */
  N_KWARG   /* name is the key, kids the value expression */
};

/* The contextual function words of tf expressions (GRAMMAR: recognised only
 * directly before "(", so a let or input may still be called `delay`). */
enum fn_kind { FN_FEEDBACK = 1, FN_SERIES, FN_PARALLEL, FN_MINREAL, FN_DELAY };
/* The fn_kind of a name, or 0. */
int fn_word(span name);
const char *fn_name(int fn);

typedef struct node {
  int kind;
  int line, col; /* where the (sub)expression starts */
  int op;        /* the operator before this node in its parent's list */
  struct node *kids, *next;
  double num;
  long ival; /* N_POW exponent, N_NAME port (0: none), N_MATRIX/N_ROW count */
  span name; /* N_NAME */
  span port; /* N_NAME: the text of k in NAME.y[k], for messages (ival saturates) */
  int cst;   /* evaluator's memo: 0 unknown, 1 constant, 2 not (s, a let in s, a signal) */
} node;

enum stmt_kind { S_LET = 1, S_INPUT, S_BLOCK, S_OUTPUT, S_DECOMPOSE, S_SIMULATE };
enum src_kind { SRC_STEP = 1, SRC_RAMP, SRC_SINE, SRC_PULSE, SRC_TABLE, SRC_IMPULSE };
enum blk_kind { BLK_TF = 1, BLK_GAIN, BLK_SUM, BLK_ZPK, BLK_SS };
/* Keyword arguments of zpk and ss (and `in` of tf and gain). */
enum kw_key { KW_ZEROS, KW_POLES, KW_GAIN, KW_A, KW_B, KW_C, KW_D, KW_X0, KW_IN, KW_Y0, KW_N };

typedef struct kwarg {
  int given;
  int line, col; /* the keyword */
  node *val;     /* expression, matrix, sig (N_NAME) or signal list (N_MATRIX) */
  int is_mtx;    /* mtx("file"): file, at fline:fcol */
  span file;
  int fline, fcol;
} kwarg;

typedef struct setting {
  int key;         /* enum deco_key */
  int line, col;   /* the key */
  node *val;       /* numeric keys */
  span word;       /* word keys (WORD or STRING content) */
  int vline, vcol; /* the value */
  struct setting *next;
} setting;

typedef struct stmt {
  int kind;
  int line, col; /* the statement keyword */
  span name;     /* let/input/block/output name, decompose's block */
  int nline, ncol;
  int sub;         /* enum src_kind or enum blk_kind */
  int sline, scol; /* the signal or block type word */
  node *arg[3];    /* positional: signal arguments; tf/gain/sum expression in arg[0] */
  int nargs;
  kwarg kw[KW_N];    /* zpk/ss keywords; kw[KW_IN] for tf and gain too */
  span file, column; /* table("file"[, column = "name"]) */
  int has_column;
  int fline, fcol, cline, ccol;
  span unit; /* output unit text (trimmed) */
  int has_unit;
  long nparts; /* decompose ... into nparts */
  int pline, pcol;
  setting *settings;
  struct stmt *next;
} stmt;

typedef struct ast {
  arena mem;
  stmt *first;
  int nstmts;
} ast;

/* Parse buf into t (arena set up here; call ast_free in every case). */
int parse_model(deco_ctx *ctx, const char *path, const char *buf, size_t len, ast *t);
void ast_free(ast *t);

/* ---- The parser's state, shared by parser.c (statements) and expr.c
 * (expressions, matrices, signals) ---- */

typedef struct parser {
  deco_ctx *ctx;
  const char *path;
  lexer lx;
  token tok;  /* the current token, not yet consumed */
  token peek; /* one token of lookahead, lexed in normal mode */
  int has_peek;
  struct node *spaced_fn; /* a function word just before a spaced "(" (a hint for errors) */
  ast *t;
} parser;

deco_loc p_loc(const parser *p, int line, int col);
/* Consumes the current token; the next one is lexed in mode. */
int p_advance(parser *p, int mode);
/* The token after the current one (lexed in normal mode). */
const token *p_peek(parser *p);
/* Raises "expected WHAT, found TOKEN" at the current token. */
int p_expected(parser *p, const char *what);
/* The closing bracket for the one opened at open (or the error with a note
 * where it opened); what lists what else could have come ("',' or ')'"). */
int p_close(parser *p, const token *open, int kind, const char *what, int mode);
node *p_node(parser *p, int kind, int line, int col);

/* expr = term { ( "+" | "-" ) term } ;  NULL on error (raised). */
node *parse_expr(parser *p);
/* matrix = "[" ... "]" ; the current token is '['. */
node *parse_matrix(parser *p);
/* sig = NAME [ "." "y" "[" INT "]" ] ; the token after it is lexed in mode. */
node *parse_sig(parser *p, int mode);
/* siglist = "[" ... "]" of signals; the current token is '['. */
node *parse_siglist(parser *p);
/* call = FNWORD "(" ... ")" when the current token starts one (*is set);
 * NULL with *is 0 when it does not, NULL with *is 1 on error (raised). */
node *parse_call_if(parser *p, int *is);

/* ---- The builder's state, shared by builder.c (passes, names, lets),
 * eval.c (expressions) and blocks.c (statements to model objects) ---- */

enum sym_kind { SYM_LET = 1, SYM_INPUT, SYM_BLOCK };

typedef struct sym {
  span name;
  int kind;  /* enum sym_kind */
  int index; /* let number, or the model's input or block index */
  stmt *st;  /* the declaring statement */
} sym;

/* A name table: open addressing over indices into an array of entries. */
typedef struct symtab {
  int *slot;
  size_t cap, count;
} symtab;

enum let_state { LET_TODO = 0, LET_ACTIVE, LET_DONE };

/* Limits of the block algebra: blocks composed of blocks nest at most this
 * deep; a Pade approximant has at most this order (beyond it the
 * coefficients span more than 10^40 for T = 1); a block or let remembers at
 * most this many distinct delay calls for check's report. */
#define LANG_MAX_COMPOSE 64
#define LANG_MAX_PADE 20
#define LANG_MAX_DELAYS 8

/* One delay(T, order) call met while evaluating a let or a block. */
typedef struct delayrec {
  double T;
  int order;
  deco_loc loc; /* the call */
} delayrec;

typedef struct letval {
  stmt *st;
  int state;    /* for the cycle search */
  int done;     /* evaluated */
  int is_const; /* no s, only constant lets: the value is c */
  int set;      /* 1 + the index of the --set override, or 0 */
  double c;
  deco_ratfn r;   /* otherwise the rational function */
  int dep0, dep1; /* its references to other lets: deps[dep0 .. dep1) */
  delayrec dly[LANG_MAX_DELAYS]; /* the delays inside it (its lets' included) */
  int ndly;
} letval;

typedef struct builder {
  deco_ctx *ctx;
  const char *path;
  const char *base_dir;
  ast t;
  sym *syms;
  int nsyms;
  symtab names; /* let, input and block names */
  stmt **outs;  /* output statements, for their own namespace */
  int nouts;
  symtab outnames;
  letval *lets;
  int nlets;
  int *deps; /* let numbers referenced by each let, see letval */
  int ndeps, cap_deps;
  deco_model *m;
  deco_env *env;
  deco_settings set;
  const deco_lang_set *over; /* --set overrides (borrowed), nover of them */
  int nover;
  deco_loc keyloc[DECO_NKEYS];       /* where each simulate key was first given */
  unsigned char *active; /* per block: being evaluated as an operand (cycle check) */
  int depth;             /* nesting of blocks evaluated as operands */
  int in_call;           /* > 0 inside a block-algebra call's arguments */
  delayrec *dly;         /* where delay calls are noted now (a let's or a block's), or NULL */
  int *ndly;
  delayrec blk_dly[LANG_MAX_DELAYS]; /* the delays of the block being built */
  int nblk_dly;
  int no_delay; /* evaluate delay(...) as 1: a block's delay-free part */
  char name[DECO_LANG_MAX_NAME + 1]; /* a NUL-terminated copy of a span */
} builder;

deco_loc b_loc(const builder *b, int line, int col);
deco_loc node_loc(const builder *b, const node *n);
/* The symbol named by span, or NULL. */
sym *b_lookup(builder *b, span name);
/* A NUL-terminated copy of a name in b->name. */
const char *b_name(builder *b, span name);

/* A complex constant; im is 0 unless imaginary literals are allowed. */
typedef struct cval {
  double re, im;
} cval;

/* 1 when n has no s and names only constant lets (memoised in n->cst). */
int node_is_const(builder *b, node *n);
/* Evaluates a constant expression (errors for s, signals, lets in s, and
 * imaginary literals unless allow_imag).  Every result is checked finite. */
int eval_const(builder *b, node *n, int allow_imag, cval *v);
/* A real constant (eval_const without imaginary values). */
int eval_real(builder *b, node *n, double *v);
/* Evaluates an expression in s to a rational function (*out is taken as
 * uninitialised; left empty on failure). */
int eval_ratfn(builder *b, node *n, deco_ratfn *out);

/* A linear combination sum c_i SIG_i, or a constant (is_const, value c). */
typedef struct lterm {
  deco_sigref sig;
  double c;
} lterm;
typedef struct lincomb {
  lterm *t;
  int n, cap;
  int is_const;
  double c;
  deco_loc loc; /* where the expression starts */
} lincomb;
void lincomb_clear(lincomb *l);
/* Merges the terms of one signal (coefficients added in source order), in
 * the order of each signal's first appearance. */
int lincomb_merge(builder *b, lincomb *l);
/* Evaluates sum()'s argument: signals with constant coefficients. */
int eval_lincomb(builder *b, node *n, lincomb *out);
/* The signal a N_NAME node refers to (an input, or a block's output). */
int resolve_sig(builder *b, const node *n, deco_sigref *ref);

/* A dense state-space system (column-major: A n-by-n, B n-by-m, C p-by-n,
 * D p-by-m, each with its row count as leading dimension), owned. */
typedef struct lss {
  int n, m, p;
  double *A, *B, *C, *D;
} lss;
void lss_clear(lss *s);
/* ssalg.c: a N_CALL node in ss(...) as a state-space system. */
int eval_ss_call(builder *b, node *n, lss *out);
/* blocks.c: the matrices of an ss block written with A =, B =, ... */
int ss_block_matrices(builder *b, stmt *s, lss *out);

/* algebra.c: a N_CALL node as a rational function. */
int eval_call(builder *b, node *n, deco_ratfn *out);
/* A call's arguments, checked against its function's form and evaluated:
 * the positional ones (systems, or delay's T) in pos, the keys with their
 * defaults.  Shared by the tf (algebra.c) and ss (ssalg.c) evaluators. */
#define LANG_MAX_CALL_ARGS 8
typedef struct callargs {
  node *pos[LANG_MAX_CALL_ARGS];
  int npos;
  double sign; /* feedback's: -1 (default) or +1 */
  double tol;  /* minreal's: > 0, or 0 (the default rule) when not given */
  int order;   /* delay's Pade order, default 6 */
  double T;    /* delay's dead time, >= 0 */
} callargs;
int call_args(builder *b, node *call, callargs *a);
/* Block y, named by n inside a call, is about to be evaluated as an operand:
 * refuses NAME.y[k], a block reached again through itself, and nesting
 * beyond LANG_MAX_COMPOSE; then marks it (block_leave unmarks). */
int block_enter(builder *b, const node *n, sym *y);
void block_leave(builder *b, sym *y);
/* The dynamics of block y named by node n inside a call (tf, zpk, gain). */
int block_ratfn(builder *b, const node *n, sym *y, deco_ratfn *out);
/* The [N/N] Pade approximant of exp(-s T) into *out. */
int pade_ratfn(builder *b, deco_loc at, double T, int N, deco_ratfn *out);
/* Notes a delay call for the let or block being evaluated (no-op outside). */
void note_delay(builder *b, const deco_loc *at, double T, int order);
/* blocks.c: a list of constants (zpk zeros/poles); allocates *re, *im. */
int eval_clist(builder *b, node *n, const char *what, double **re, double **im, int *len);
/* A zpk statement's zeros, poles and gain, evaluated (owned: zpk_args_free;
 * left empty on failure). */
typedef struct zpk_args {
  double *zre, *zim, *pre, *pim, k;
  int nz, np;
} zpk_args;
int zpk_args_eval(builder *b, stmt *s, zpk_args *z);
void zpk_args_free(zpk_args *z);

/* blocks.c: one function per statement kind of the second pass. */
int build_input(builder *b, stmt *s, const sym *y);
int build_block(builder *b, stmt *s, const sym *y);
int build_output(builder *b, stmt *s);
int build_decompose(builder *b, stmt *s);
int build_simulate(builder *b, stmt *s);

#endif
