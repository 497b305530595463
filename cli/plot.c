/* `decosim plot RUN.csv -o FILE [--json RUN.json]`: the figure of a saved
 * run, drawn by the same sink as `run --plot` from the CSV that `run -o`
 * wrote (with `--csv-exact`, its exact columns too).  The CSV is read twice,
 * a line at a time (the span, then the samples), so memory is that of the
 * figure whatever the file's length.  The JSON, when given, names the run
 * (model, method, step, precision, coupling) in the figure's head.
 *
 * A CSV that is not one `run -o` writes is an error at its place
 * (FILE:LINE:COL), exit status 2. */
#include "cli.h"
#include "diag.h"

#include <errno.h>
#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct plot_opts {
  const char *csv;    /* RUN.csv, borrowed from argv */
  const char *output; /* -o FILE */
  const char *json;   /* --json RUN.json, or NULL */
  int quiet;
} plot_opts;

/* The CSV's columns: p outputs, and their exact columns when present. */
typedef struct csv_cols {
  int p, exact;
  char **names, **units;
  size_t rows;
  double t_end;
} csv_cols;

void cli_print_plot_help(FILE *out) {
  fputs("Usage: decosim plot RUN.csv -o FILE [options]\n"
        "\n"
        "Draw a saved run (the CSV of 'decosim run -o') as 'run --plot' draws it: a\n"
        "panel per output (the first 16) over t, and when the CSV has the exact\n"
        "columns ('run --csv-exact') the exact solution dashed under the run and the\n"
        "error below each panel.\n"
        "\n"
        "  -o, --output FILE    the figure: .png (1600x1200), .svg or .pdf (required)\n"
        "  --json FILE          the run's JSON summary ('run --json'): its model,\n"
        "                       method, step, precision and coupling head the figure\n"
        "  --quiet              print nothing but warnings and errors\n"
        "  -h, --help           show this help\n"
        "  --version            show the version\n"
        "\n"
        "Exit status: 0 success, 1 a failed write, 2 bad input or usage (a CSV that\n"
        "is not one 'run -o' writes is named at its line and column).\n",
        out);
}

static int option(int argc, char **argv, int *i, void *v) {
  plot_opts *o = v;
  const char *a = argv[*i];
  if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
    cli_print_plot_help(stdout);
    return CLI_OK;
  }
  if (strcmp(a, "--version") == 0) {
    cli_print_version(stdout);
    return CLI_OK;
  }
  if (strcmp(a, "--quiet") == 0) {
    o->quiet = 1;
    return CLI_CONTINUE;
  }
  const char **slot = strcmp(a, "-o") == 0 || strcmp(a, "--output") == 0 ? &o->output
                      : strcmp(a, "--json") == 0                         ? &o->json
                                                                         : NULL;
  if (!slot) return cli_usage_error("unknown option '%s'", a);
  if (*slot) return cli_usage_error("%s is given twice: it takes one value", a);
  if (*i + 1 >= argc || !argv[*i + 1][0]) return cli_usage_error("%s needs a value", a);
  *slot = argv[++*i];
  return CLI_CONTINUE;
}

static int place_error(const char *file, size_t line, size_t col, const char *msg) {
  fprintf(stderr, "%s:%zu:%zu: error: %s\n", file, line, col, msg);
  return CLI_USAGE;
}

/* The next cell of line at *pos (RFC 4180: a quoted cell may hold commas
 * and doubled quotes) into buf; *pos moves past its comma.  Returns 0 at
 * the line's end, -1 for a cell that does not fit or an open quote. */
static int next_cell(const char *line, size_t *pos, char *buf, size_t cap) {
  size_t i = *pos, n = 0;
  if (line[i] == '\0' || line[i] == '\n' || line[i] == '\r') return 0;
  if (line[i] == '"') {
    for (i++;; i++) {
      if (line[i] == '\0') return -1;
      if (line[i] == '"') {
        if (line[i + 1] != '"') break;
        i++;
      }
      if (n + 1 >= cap) return -1;
      buf[n++] = line[i];
    }
    i++;
  } else {
    for (; line[i] && line[i] != ',' && line[i] != '\n' && line[i] != '\r'; i++) {
      if (n + 1 >= cap) return -1;
      buf[n++] = line[i];
    }
  }
  buf[n] = '\0';
  if (line[i] == ',') i++;
  else if (line[i] && line[i] != '\n' && line[i] != '\r') return -1;
  *pos = i;
  return 1;
}

/* "NAME [unit]" into name and unit; *exact = 1 for "NAME exact [unit]". */
static void split_header(char *cell, char **name, char **unit, int *exact) {
  *unit = "";
  size_t n = strlen(cell);
  char *br = strstr(cell, " [");
  if (br && n > 0 && cell[n - 1] == ']') {
    cell[n - 1] = '\0';
    *br = '\0';
    *unit = br + 2;
  }
  n = strlen(cell);
  *exact = n > 6 && strcmp(cell + n - 6, " exact") == 0;
  if (*exact) cell[n - 6] = '\0';
  *name = cell;
}

static void cols_clear(csv_cols *c) {
  for (int i = 0; i < c->p; i++) {
    free(c->names ? c->names[i] : NULL);
    free(c->units ? c->units[i] : NULL);
  }
  free(c->names);
  free(c->units);
}

/* The header line: "t [s]", the outputs, then their exact columns (all or
 * none, in the same order). */
static int read_header(const char *file, const char *line, csv_cols *c) {
  char cell[4096];
  size_t pos = 0;
  int k = next_cell(line, &pos, cell, sizeof cell);
  if (k != 1 || strcmp(cell, "t [s]") != 0)
    return place_error(file, 1, 1, "not a CSV of 'decosim run -o': its first cell is not "
                                   "\"t [s]\"");
  int cap = 16, nex = 0;
  c->names = malloc((size_t)cap * sizeof *c->names);
  c->units = malloc((size_t)cap * sizeof *c->units);
  for (;;) {
    size_t at = pos;
    if ((k = next_cell(line, &pos, cell, sizeof cell)) <= 0) {
      if (k < 0) return place_error(file, 1, at + 1, "a header cell is too long or unclosed");
      break;
    }
    char *name, *unit;
    int exact;
    split_header(cell, &name, &unit, &exact);
    if (exact) {
      if (nex >= c->p || strcmp(name, c->names[nex]) != 0)
        return place_error(file, 1, at + 1,
                           "an exact column must follow the outputs, in their order");
      nex++;
      continue;
    }
    if (nex > 0) return place_error(file, 1, at + 1, "an output after the exact columns");
    if (c->p == cap) {
      cap *= 2;
      c->names = realloc(c->names, (size_t)cap * sizeof *c->names);
      c->units = realloc(c->units, (size_t)cap * sizeof *c->units);
    }
    c->names[c->p] = strdup(name);
    c->units[c->p] = strdup(unit);
    c->p++;
  }
  if (c->p == 0) return place_error(file, 1, pos + 1, "no output columns");
  if (nex != 0 && nex != c->p)
    return place_error(file, 1, pos + 1, "exact columns for some outputs only");
  c->exact = nex > 0;
  return CLI_OK;
}

/* One sample line into t, y and yex (empty cells: NaN). */
static int read_row(const char *file, size_t lineno, const char *line, const csv_cols *c,
                    double *t, double *y, double *yex) {
  char cell[128];
  size_t pos = 0;
  int ncols = 1 + c->p * (c->exact ? 2 : 1);
  for (int j = 0; j < ncols; j++) {
    size_t at = pos;
    int k = next_cell(line, &pos, cell, sizeof cell);
    if (k <= 0)
      return place_error(file, lineno, at + 1,
                         k < 0 ? "a cell is too long or unclosed" : "fewer cells than the header");
    double v = NAN;
    if (cell[0]) {
      char *end;
      errno = 0;
      v = strtod(cell, &end);
      if (*end || errno == ERANGE)
        return place_error(file, lineno, at + 1, "a cell that is not a number");
    }
    if (j == 0) *t = v;
    else if (j <= c->p) y[j - 1] = v;
    else yex[j - 1 - c->p] = v;
  }
  if (line[pos] && line[pos] != '\n' && line[pos] != '\r')
    return place_error(file, lineno, pos + 1, "more cells than the header");
  if (!isfinite(*t)) return place_error(file, lineno, 1, "the time is empty");
  return CLI_OK;
}

/* Pass 1: the header, the rows and the span. */
static int scan(const char *file, FILE *f, csv_cols *c) {
  char *line = NULL;
  size_t cap = 0, lineno = 0;
  int rc = CLI_OK;
  double *y = NULL, *yex = NULL;
  while (rc == CLI_OK && getline(&line, &cap, f) >= 0) {
    lineno++;
    if (lineno == 1) {
      rc = read_header(file, line, c);
      y = calloc((size_t)c->p + 1, sizeof *y);
      yex = calloc((size_t)c->p + 1, sizeof *yex);
      continue;
    }
    double t = 0.0;
    rc = read_row(file, lineno, line, c, &t, y, yex);
    if (rc == CLI_OK && c->rows > 0 && !(t >= c->t_end))
      rc = place_error(file, lineno, 1, "the times go back");
    c->t_end = t;
    c->rows++;
  }
  if (rc == CLI_OK && lineno == 0) rc = place_error(file, 1, 1, "an empty file");
  if (rc == CLI_OK && c->rows == 0) rc = place_error(file, 2, 1, "no samples");
  free(line);
  free(y);
  free(yex);
  return rc;
}

/* The figure's head from the run's JSON. */
static int title_from(const char *path, char *title, size_t n) {
  json_error_t err;
  json_t *doc = json_load_file(path, 0, &err);
  if (!doc) {
    fprintf(stderr, "%s:%d:%d: error: %s\n", path, err.line, err.column, err.text);
    return CLI_USAGE;
  }
  const char *model = json_string_value(json_object_get(doc, "model"));
  const char *method = json_string_value(json_object_get(doc, "method"));
  json_t *h = json_object_get(doc, "h");
  if (!model || !method || !json_is_number(h)) {
    fprintf(stderr, "decosim: %s: not a 'run --json' summary (no model, method or h)\n", path);
    json_decref(doc);
    return CLI_USAGE;
  }
  const char *prec = json_string_value(json_object_get(doc, "precision"));
  const char *cpl = json_string_value(json_object_get(doc, "coupling"));
  snprintf(title, n, "%s: %s, h = %g s, %s precision, %s coupling", model, method,
           json_number_value(h), prec ? prec : "double", cpl ? cpl : "stage");
  json_decref(doc);
  return CLI_OK;
}

/* Pass 2: every sample to the figure. */
static int feed(deco_ctx *ctx, const char *file, FILE *f, const csv_cols *c, deco_sink *s) {
  char *line = NULL;
  size_t cap = 0, lineno = 0;
  double *y = calloc((size_t)c->p, sizeof *y), *yex = calloc((size_t)c->p, sizeof *yex);
  int rc = y && yex ? CLI_OK : CLI_FAILED;
  while (rc == CLI_OK && getline(&line, &cap, f) >= 0) {
    if (++lineno == 1) continue;
    double t = 0.0;
    rc = read_row(file, lineno, line, c, &t, y, yex);
    if (rc == CLI_OK &&
        deco_sink_write_exact(ctx, s, t, y, c->exact ? yex : NULL) != DECO_OK)
      rc = CLI_FAILED;
  }
  free(line);
  free(y);
  free(yex);
  return rc;
}

static int draw(const plot_opts *o, FILE *f, const csv_cols *c, const char *title) {
  deco_ctx *ctx = deco_ctx_alloc();
  cli_outputs outs;
  memset(&outs, 0, sizeof outs);
  deco_outfile *out = NULL;
  deco_sink *s = NULL;
  int rc = ctx ? cli_outputs_plan(&outs, ctx, o->output, "-o", DECO_OUTFILE_WHOLE, &out)
               : CLI_FAILED;
  if (rc == CLI_OK) rc = cli_outputs_create(&outs, ctx);
  if (rc == CLI_OK && !(s = deco_sink_plot_alloc_file(ctx, out))) rc = CLI_FAILED;
  deco_sink_header hdr = {c->p, (const char *const *)c->names, (const char *const *)c->units,
                          c->rows, c->t_end, title[0] ? title : NULL, 0.0};
  if (rc == CLI_OK && deco_sink_open(ctx, s, &hdr) != DECO_OK) rc = CLI_FAILED;
  if (rc == CLI_OK) rc = feed(ctx, o->csv, f, c, s);
  if (rc == CLI_OK && deco_sink_commit(ctx, s) != DECO_OK) rc = CLI_FAILED;
  diag_source src = {o->csv, NULL, 0};
  if (ctx) diag_print_warnings(stderr, &src, ctx, 0);
  if (ctx && deco_ctx_status(ctx) != DECO_OK) diag_print_error(stderr, &src, ctx, 0);
  if (rc == CLI_OK && !o->quiet)
    printf("figure     %s (%zu sample%s of %d output%s)\n", o->output, c->rows,
           c->rows == 1 ? "" : "s", c->p, c->p == 1 ? "" : "s");
  deco_sink_free(s);
  cli_outputs_free(&outs);
  deco_ctx_free(ctx);
  return rc;
}

int cli_plot(int argc, char **argv) {
  plot_opts o;
  memset(&o, 0, sizeof o);
  int rc = cli_parse_command(argc, argv, "plot", option, &o, &o.csv);
  if (rc != CLI_CONTINUE) return rc;
  if (!o.output) return cli_usage_error("plot needs -o FILE (.png, .svg or .pdf)");
  if ((rc = cli_check_figure("-o", o.output)) != CLI_CONTINUE) return rc;
  char title[600] = "";
  if (o.json && (rc = title_from(o.json, title, sizeof title)) != CLI_OK) return rc;
  FILE *f = fopen(o.csv, "r");
  if (!f) {
    fprintf(stderr, "decosim: cannot read '%s': %s\n", o.csv, strerror(errno));
    return CLI_USAGE;
  }
  csv_cols c;
  memset(&c, 0, sizeof c);
  rc = scan(o.csv, f, &c);
  if (rc == CLI_OK) {
    rewind(f);
    rc = draw(&o, f, &c, title);
  }
  fclose(f);
  cols_clear(&c);
  return rc;
}
