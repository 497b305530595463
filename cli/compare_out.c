/* `decosim compare`: the tables and the JSON (see compare.h). */
#include "compare.h"
#include "json_util.h"

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#define NUM_MAX 32

int compare_lane_workers(const compare_lane *l) {
  return (l->mpi ? l->ranks - 1 : 1) * (l->threads > 0 ? l->threads : 1);
}

/* "5 threads", "2 computing ranks", "2 computing ranks x 3 threads". */
void compare_describe_workers(const compare_lane *l, char *buf, size_t size) {
  int t = l->threads > 0 ? l->threads : 1;
  if (!l->mpi)
    snprintf(buf, size, "%d thread%s", t, t == 1 ? "" : "s");
  else if (l->threads > 0)
    snprintf(buf, size, "%d computing rank%s x %d thread%s", l->ranks - 1, l->ranks == 2 ? "" : "s",
             t, t == 1 ? "" : "s");
  else
    snprintf(buf, size, "%d computing rank%s", l->ranks - 1, l->ranks == 2 ? "" : "s");
}

/* ---- A run's summary ---- */

static json_t *output_at(const compare_run *r, int i) {
  return json_array_get(json_object_get(r->doc, "outputs"), (size_t)i);
}

int compare_noutputs(const compare_run *r) {
  return (int)json_array_size(json_object_get(r->doc, "outputs"));
}

const char *compare_output_name(const compare_run *r, int i) {
  return json_string_value(json_object_get(output_at(r, i), "name"));
}

/* A real field of output i (NaN when null). */
double compare_output_real(const compare_run *r, int i, const char *key) {
  json_t *v = json_object_get(output_at(r, i), key);
  return json_is_number(v) ? json_number_value(v) : NAN;
}

static double doc_real(const compare_run *r, const char *key) {
  json_t *v = json_object_get(r->doc, key);
  return json_is_number(v) ? json_number_value(v) : NAN;
}

const compare_run *compare_serial_of(const compare_state *c, int q) {
  for (int i = 0; i < c->nruns; i++)
    if (c->runs[i].prec == q && c->runs[i].lane == &c->lanes[0])
      return &c->runs[i];
  return NULL;
}

/* ---- The tables ---- */

static void fmt(char *buf, double v, int digits) {
  if (isfinite(v))
    snprintf(buf, NUM_MAX, "%.*g", digits, v);
  else
    snprintf(buf, NUM_MAX, "-");
}

/* The largest |final - serial's final| and |final - exact| of output i over
 * the runs of precision q (NaN when no pair is known). */
static void largest_diffs(const compare_state *c, const compare_run *serial, int i,
                          double *d_serial, double *d_exact) {
  double s = compare_output_real(serial, i, "final"),
         e = compare_output_real(serial, i, "exact_final");
  *d_serial = *d_exact = NAN;
  for (int k = 0; k < c->nruns; k++) {
    const compare_run *r = &c->runs[k];
    if (r->prec != serial->prec)
      continue;
    double v = compare_output_real(r, i, "final");
    double ds = fabs(v - s), de = fabs(v - e);
    if (isfinite(ds) && !(ds <= *d_serial))
      *d_serial = ds;
    if (isfinite(de) && !(de <= *d_exact))
      *d_exact = de;
  }
}

static void print_lane(FILE *out, const compare_state *c, const compare_lane *l) {
  fprintf(out, "%-10s ", l->name);
  if (l->skip) {
    fprintf(out, "skipped: %s\n", l->skip);
    return;
  }
  const compare_run *r = NULL;
  for (int k = 0; k < c->nruns && !r; k++)
    if (c->runs[k].lane == l)
      r = &c->runs[k];
  if (!r)
    return;
  int w = (int)json_integer_value(json_object_get(r->doc, "workers"));
  char what[64];
  compare_describe_workers(l, what, sizeof what);
  fprintf(out, "%d worker%s", w, w == 1 ? "" : "s");
  if (l->mpi)
    fprintf(out, ": mpirun%s -np %d (rank 0 gathers), %s",
            l->oversubscribe ? " --oversubscribe" : "", l->ranks, what);
  else if (l->threads > 0)
    fprintf(out, ": %s asked", what);
  if (w != compare_lane_workers(l))
    fputs(" (fewer: see the warning)", out);
  fputc('\n', out);
}

static void print_header(FILE *out, const compare_state *c) {
  const compare_run *s = &c->runs[0];
  char a[NUM_MAX];
  fprintf(out, "model      %s\n", c->o->model);
  fprintf(out, "method     %s\n", json_string_value(json_object_get(s->doc, "method")));
  fmt(a, doc_real(s, "h"), 10);
  fprintf(out, "h          %s\n", a);
  fmt(a, doc_real(s, "t_end"), 10);
  fprintf(out, "t_end      %s\n", a);
  const char *cpl = json_string_value(json_object_get(s->doc, "coupling"));
  if (cpl && strcmp(cpl, "jacobi") == 0) {
    fmt(a, doc_real(s, "coupling_step"), 10);
    fprintf(out, "coupling   jacobi, macro step %s s (every backend against serial jacobi)\n", a);
  }
  for (int i = 0; i < c->nlanes; i++)
    print_lane(out, c, &c->lanes[i]);
}

#define MAX_COLS (COMPARE_MAX_BACKENDS + 4)

/* The numbers of output i's row (exact, each run's final, the two largest
 * differences); returns how many. */
static int row_cells(const compare_state *c, const compare_run *serial, int i,
                     char cells[MAX_COLS][NUM_MAX]) {
  int n = 0;
  fmt(cells[n++], compare_output_real(serial, i, "exact_final"), 15);
  for (int k = 0; k < c->nruns; k++)
    if (c->runs[k].prec == serial->prec)
      fmt(cells[n++], compare_output_real(&c->runs[k], i, "final"), 15);
  double ds, de;
  largest_diffs(c, serial, i, &ds, &de);
  fmt(cells[n++], ds, 3);
  fmt(cells[n++], de, 3);
  return n;
}

static void print_bitwise(FILE *out, const compare_state *c, int q) {
  int others = 0, differ = 0;
  for (int k = 0; k < c->nruns; k++)
    if (c->runs[k].prec == q && c->runs[k].lane != &c->lanes[0]) {
      others++;
      differ += !c->runs[k].identical;
    }
  fputs("bitwise identical to serial: ", out);
  if (others == 0) {
    fputs("no other backend ran\n", out);
    return;
  }
  fputs(differ ? "NO, differ: " : "yes (", out);
  const char *sep = "";
  for (int k = 0; k < c->nruns; k++) {
    const compare_run *r = &c->runs[k];
    if (r->prec != q || r->lane == &c->lanes[0] || (differ && r->identical))
      continue;
    fprintf(out, "%s%s", sep, r->lane->name);
    sep = ", ";
  }
  fputs(differ ? "\n" : ": every sample of every output, byte for byte)\n", out);
}

static void print_table(FILE *out, const compare_state *c, int q) {
  const compare_run *serial = compare_serial_of(c, q);
  const char *head[MAX_COLS];
  int nh = 0;
  head[nh++] = "output";
  head[nh++] = "exact";
  for (int k = 0; k < c->nruns; k++)
    if (c->runs[k].prec == q)
      head[nh++] = c->runs[k].lane->name;
  head[nh++] = "vs serial";
  head[nh++] = "vs exact";
  size_t w[MAX_COLS];
  char cells[MAX_COLS][NUM_MAX];
  /* Widths in display columns (cli_text_width): a name or a cell may hold
   * UTF-8. */
  for (int j = 0; j < nh; j++)
    w[j] = cli_text_width(head[j]);
  int p = compare_noutputs(serial);
  for (int i = 0; i < p; i++) {
    if (cli_text_width(compare_output_name(serial, i)) > w[0])
      w[0] = cli_text_width(compare_output_name(serial, i));
    int n = row_cells(c, serial, i, cells);
    for (int j = 0; j < n; j++)
      if (cli_text_width(cells[j]) > w[j + 1])
        w[j + 1] = cli_text_width(cells[j]);
  }
  fprintf(out, "\nprecision %s\n", c->prec[q]);
  cli_text_pad(out, head[0], w[0], 0);
  for (int j = 1; j < nh; j++) {
    fputs("  ", out);
    cli_text_pad(out, head[j], w[j], 1);
  }
  fputc('\n', out);
  for (int i = 0; i < p; i++) {
    int n = row_cells(c, serial, i, cells);
    cli_text_pad(out, compare_output_name(serial, i), w[0], 0);
    for (int j = 0; j < n; j++) {
      fputs("  ", out);
      cli_text_pad(out, cells[j], w[j + 1], 1);
    }
    fputc('\n', out);
  }
  print_bitwise(out, c, q);
  fputs("wall time  ", out);
  for (int k = 0, first = 1; k < c->nruns; k++)
    if (c->runs[k].prec == q) {
      char a[NUM_MAX];
      fmt(a, doc_real(&c->runs[k], "wall_s"), 3);
      fprintf(out, "%s%s %s s", first ? "" : ", ", c->runs[k].lane->name, a);
      first = 0;
    }
  fputs(" (the integration of each run)\n", out);
}

void compare_print_tables(FILE *out, const compare_state *c) {
  print_header(out, c);
  for (int q = 0; q < c->nprec; q++)
    print_table(out, c, q);
  fputs("\nvs serial: the largest |final - serial's final| over the backends; vs exact: the\n"
        "largest |final - exact| over every backend, serial included\n",
        out);
}

/* ---- JSON ---- */

/* A field of a run's summary, shared (the summary keeps its own). */
static void put_copy(json_t *obj, const char *key, json_t *value, int *ok) {
  if (!value || json_object_set(obj, key, value) != 0)
    *ok = 0;
}

/* [{"name", "final"}] of a run, final from its field key. */
static json_t *finals_array(const compare_run *r, const char *key, int *ok) {
  json_t *arr = json_array();
  if (!arr)
    *ok = 0;
  for (int i = 0; arr && i < compare_noutputs(r); i++) {
    json_t *o = json_object();
    if (o) {
      put_copy(o, "name", json_object_get(output_at(r, i), "name"), ok);
      put_copy(o, "final", json_object_get(output_at(r, i), key), ok);
    }
    append(arr, o, ok);
  }
  return arr;
}

static json_t *runs_array(const compare_state *c, int *ok) {
  json_t *arr = json_array();
  if (!arr)
    *ok = 0;
  for (int k = 0; arr && k < c->nruns; k++) {
    const compare_run *r = &c->runs[k];
    json_t *o = json_object();
    if (o) {
      put(o, "backend", json_string(r->lane->name), ok);
      put_copy(o, "workers", json_object_get(r->doc, "workers"), ok);
      put(o, "precision", json_string(c->prec[r->prec]), ok);
      put(o, "outputs", finals_array(r, "final", ok), ok);
      put(o, "identical_to_serial", json_boolean(r->identical), ok);
      put_copy(o, "wall_s", json_object_get(r->doc, "wall_s"), ok);
    }
    append(arr, o, ok);
  }
  return arr;
}

/* {"double": bool | null, "single": bool | null}: null for a precision
 * that was not run. */
static json_t *bitwise_object(const compare_state *c, int *ok) {
  static const char *const names[] = {"double", "single"};
  json_t *o = json_object();
  if (!o)
    *ok = 0;
  for (int n = 0; o && n < 2; n++) {
    int q = -1, all = 1;
    for (int j = 0; j < c->nprec; j++)
      if (strcmp(c->prec[j], names[n]) == 0)
        q = j;
    for (int k = 0; k < c->nruns; k++)
      if (c->runs[k].prec == q && !c->runs[k].identical)
        all = 0;
    put(o, names[n], q < 0 ? json_null() : json_boolean(all), ok);
  }
  return o;
}

static json_t *skipped_array(const compare_state *c, int *ok) {
  json_t *arr = json_array();
  if (!arr)
    *ok = 0;
  for (int i = 0; arr && i < c->nlanes; i++) {
    if (!c->lanes[i].skip)
      continue;
    json_t *o = json_object();
    if (o) {
      put(o, "backend", json_string(c->lanes[i].name), ok);
      put(o, "reason", json_string(c->lanes[i].skip), ok);
    }
    append(arr, o, ok);
  }
  return arr;
}

static json_t *compare_object(const compare_state *c) {
  const compare_run *s = &c->runs[0];
  json_t *o = json_object();
  int ok = o != NULL;
  if (!ok)
    return NULL;
  put(o, "model", json_string(c->o->model), &ok);
  put(o, "set", cli_sets_json(&c->o->sets), &ok);
  put_copy(o, "method", json_object_get(s->doc, "method"), &ok);
  put_copy(o, "h", json_object_get(s->doc, "h"), &ok);
  put_copy(o, "t_end", json_object_get(s->doc, "t_end"), &ok);
  put_copy(o, "coupling", json_object_get(s->doc, "coupling"), &ok);
  put_copy(o, "coupling_step", json_object_get(s->doc, "coupling_step"), &ok);
  put(o, "runs", runs_array(c, &ok), &ok);
  put(o, "exact", finals_array(s, "exact_final", &ok), &ok);
  put(o, "bitwise_identical", bitwise_object(c, &ok), &ok);
  put(o, "skipped", skipped_array(c, &ok), &ok);
  if (!ok) {
    json_decref(o);
    return NULL;
  }
  return o;
}

int compare_write_json(FILE *f, const void *arg) {
  json_t *o = compare_object(arg);
  if (!o)
    return -1;
  int rc = cli_json_dump(o, f);
  json_decref(o);
  return rc;
}
