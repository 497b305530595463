/* `decosim compare`: the runs (see compare.h).  Each is `decosim run` of
 * this binary as a child process (child.c), with its CSV, JSON and output in
 * the private directory; mpi and hybrid through mpirun. */
#include "child.h"
#include "compare.h"

#include <errno.h>
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define MAX_ARGS (40 + 2 * CLI_MAX_SETS) /* the fixed ones, and each --set */
#define TAIL_LINES 20
#define TAIL_BYTES 4096
#define SCAN_BYTES 65536 /* of a child's output, searched for mpirun's refusals */

/* ---- One run ---- */

typedef struct child_cmd {
  char *argv[MAX_ARGS];
  int argc;
  char np[16], threads[16];
  char csv[PATH_MAX], json[PATH_MAX], log[PATH_MAX];
} child_cmd;

static void add(child_cmd *k, const char *arg) {
  if (k->argc < MAX_ARGS - 1)
    k->argv[k->argc++] = (char *)arg;
  k->argv[k->argc] = NULL;
}

static int file_in_dir(const compare_state *c, char *buf, const compare_run *r, const char *ext) {
  int n = snprintf(buf, PATH_MAX, "%s/%s-%s.%s", c->dir, r->lane->name, c->prec[r->prec], ext);
  return n > 0 && n < PATH_MAX;
}

/* `[mpirun [--oversubscribe] -np P] decosim run --backend B --precision P
 * [the settings given] [--threads T] -o CSV --json JSON --quiet -- MODEL`:
 * the model last, after "--", whatever its name. */
static int build_cmd(const compare_state *c, const compare_run *r, child_cmd *k) {
  const compare_lane *l = r->lane;
  memset(k, 0, sizeof *k);
  if (!file_in_dir(c, k->csv, r, "csv") || !file_in_dir(c, k->json, r, "json") ||
      !file_in_dir(c, k->log, r, "log"))
    return 0;
  if (l->mpi) {
    add(k, c->mpirun);
    if (l->oversubscribe)
      add(k, "--oversubscribe");
    snprintf(k->np, sizeof k->np, "%d", l->ranks);
    add(k, "-np");
    add(k, k->np);
  }
  add(k, c->exe);
  add(k, "run");
  add(k, "--backend");
  add(k, l->name);
  add(k, "--precision");
  add(k, c->prec[r->prec]);
  static const int passed[] = {OPT_METHOD, OPT_STEP, OPT_T_END, OPT_DT_OUT, OPT_COUPLING,
                               OPT_COUPLING_STEP};
  for (size_t i = 0; i < sizeof passed / sizeof *passed; i++)
    if (c->o->text[passed[i]]) {
      add(k, compare_opt_names[passed[i]]);
      add(k, c->o->text[passed[i]]);
    }
  for (int i = 0; i < c->o->sets.n; i++) {
    add(k, "--set");
    add(k, c->o->set_text[i]);
  }
  if (l->threads > 0) {
    snprintf(k->threads, sizeof k->threads, "%d", l->threads);
    add(k, "--threads");
    add(k, k->threads);
  }
  add(k, "-o");
  add(k, k->csv);
  add(k, "--json");
  add(k, k->json);
  add(k, "--quiet");
  add(k, "--");
  add(k, c->o->model);
  return 1;
}

/* Whether the first SCAN_BYTES of the file at path contain any of needles
 * (NULL-terminated). */
static int mentions(const char *path, const char *const *needles) {
  FILE *f = fopen(path, "rb");
  if (!f)
    return 0;
  char *buf = malloc(SCAN_BYTES + 1);
  size_t n = buf ? fread(buf, 1, SCAN_BYTES, f) : 0;
  fclose(f);
  if (!buf)
    return 0;
  buf[n] = '\0';
  int hit = 0;
  for (int i = 0; needles[i] && !hit; i++)
    hit = strstr(buf, needles[i]) != NULL;
  free(buf);
  return hit;
}

/* The command as a shell would take it back: an argument with anything
 * but letters, digits and ,./:=@_+- in single quotes. */
static void print_command(const child_cmd *k) {
  fputs("decosim: the command was:", stderr);
  for (int i = 0; i < k->argc; i++) {
    const char *a = k->argv[i];
    int plain = a[0] != '\0';
    for (const char *p = a; *p && plain; p++)
      plain = (*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9') ||
              strchr(",./:=@_+-", *p) != NULL;
    if (plain) {
      fprintf(stderr, " %s", a);
      continue;
    }
    fputs(" '", stderr);
    for (const char *p = a; *p; p++)
      if (*p == '\'')
        fputs("'\\''", stderr);
      else
        fputc(*p, stderr);
    fputc('\'', stderr);
  }
  fputc('\n', stderr);
}

/* The last lines of a run's output, indented; a partial file it says it
 * left is in the private directory, which goes at the end, so not named. */
static void print_tail(const compare_state *c, const child_cmd *k) {
  char tail[TAIL_BYTES], left[PATH_MAX + 40];
  snprintf(left, sizeof left, "decosim: partial output left in %s/", c->dir);
  child_tail(k->log, TAIL_LINES, tail, sizeof tail);
  if (!tail[0]) {
    fputs("  (it printed nothing)\n", stderr);
    return;
  }
  for (char *line = tail; line;) {
    char *nl = strchr(line, '\n');
    if (nl)
      *nl = '\0';
    if (strncmp(line, left, strlen(left)) != 0)
      fprintf(stderr, "  %s\n", line);
    line = nl ? nl + 1 : NULL;
  }
}

/* The message of the first error line of a run's output ("decosim: error:
 * MSG", or a usage error "decosim: MSG"), else its first line. */
static void first_error(const char *log, char *buf, size_t size) {
  FILE *f = fopen(log, "r");
  char line[1024];
  buf[0] = '\0';
  while (f && fgets(line, sizeof line, f)) {
    line[strcspn(line, "\n")] = '\0';
    const char *msg = strncmp(line, "decosim: error: ", 16) == 0 ? line + 16
                      : strncmp(line, "decosim: ", 9) == 0       ? line + 9
                                                                 : NULL;
    if (msg || !buf[0]) {
      /* Cut to the buffer: a reason, not the whole story (the table shows it). */
      const char *src = msg ? msg : line;
      size_t n = strlen(src) < size ? strlen(src) : size - 1;
      memcpy(buf, src, n);
      buf[n] = '\0';
    }
    if (msg)
      break;
  }
  if (f)
    fclose(f);
  if (!buf[0])
    snprintf(buf, size, "it refused the run (exit status 2) and said nothing");
}

/* A run that ended otherwise than with status 0.  Returns CLI_CONTINUE when
 * the backend is to be skipped. */
static int run_failed(const compare_state *c, compare_run *r, const child_cmd *k, int end,
                      int code) {
  const char *b = r->lane->name, *p = c->prec[r->prec];
  static const char *const root[] = {"OMPI_ALLOW_RUN_AS_ROOT", "allow-run-as-root", NULL};
  if (r->lane->mpi && end == CHILD_EXITED && mentions(k->log, root)) {
    fprintf(stderr,
            "decosim: error: mpirun refuses to run as root (the %s run, %s); to allow it:\n"
            "  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1\n"
            "and run compare again\n",
            b, p);
    return CLI_USAGE;
  }
  if (end == CHILD_NOT_STARTED) {
    fprintf(stderr, "decosim: error: cannot start the %s run (%s): %s\n", b, p, strerror(code));
    print_command(k);
    return CLI_FAILED;
  }
  /* Status 2 after serial took the same input: what this backend cannot
   * run (an implicit method on mpi), a fact about it rather than a failure;
   * from serial, bad input the checks here missed. */
  if (end == CHILD_EXITED && code == CLI_USAGE && r->lane != &c->lanes[0]) {
    first_error(k->log, r->lane->refusal, sizeof r->lane->refusal);
    r->lane->skip = r->lane->refusal;
    return CLI_CONTINUE;
  }
  if (end == CHILD_SIGNALLED)
    fprintf(stderr,
            "decosim: error: the %s run (%s) was ended by signal %d (%s); its last "
            "output:\n",
            b, p, code, strsignal(code));
  else if (code == CLI_USAGE)
    fprintf(stderr, "decosim: error: the serial run (%s) refused its input (exit status 2):\n", p);
  else
    fprintf(stderr, "decosim: error: the %s run (%s) failed (exit status %d); its last output:\n",
            b, p, code);
  print_tail(c, k);
  print_command(k);
  return end == CHILD_EXITED && code == CLI_USAGE ? CLI_USAGE : CLI_FAILED;
}

/* Whether the message of a warning line was printed already: by this
 * process (the model's own warnings, which every run repeats) or relayed
 * from an earlier run. */
static int said_before(const compare_state *c, const char *msg) {
  for (int i = 0; i < deco_ctx_nwarnings(c->ctx); i++)
    if (strcmp(deco_ctx_warning_message(c->ctx, i), msg) == 0)
      return 1;
  for (int i = 0; i < c->nrelayed; i++)
    if (strcmp(c->relayed[i], msg) == 0)
      return 1;
  return 0;
}

/* The warnings of a run that succeeded (one line each: "decosim: warning:
 * ..." or "FILE:LINE:COL: warning: ..."), each message once: a backend's own
 * (fewer threads than asked) says why its workers differ. */
static void relay_warnings(compare_state *c, const char *log) {
  FILE *f = fopen(log, "r");
  if (!f)
    return;
  char line[1024];
  while (fgets(line, sizeof line, f)) {
    line[strcspn(line, "\n")] = '\0';
    const char *w = line[0] != ' ' ? strstr(line, ": warning: ") : NULL;
    if (!w)
      continue;
    const char *msg = w + strlen(": warning: ");
    if (said_before(c, msg))
      continue;
    fprintf(stderr, "%s\n", line);
    if (c->nrelayed < COMPARE_MAX_RELAYED) {
      char *copy = malloc(strlen(msg) + 1);
      if (copy)
        c->relayed[c->nrelayed++] = strcpy(copy, msg);
    }
  }
  fclose(f);
}

static int number_or_null(json_t *v) {
  return v && (json_is_number(v) || json_is_null(v));
}

/* The fields compare reads, each of its type: the summary of a run of this
 * same binary, so a mismatch is a bug, reported rather than trusted. */
static int summary_ok(const json_t *doc, const compare_run *serial) {
  json_t *outs = json_object_get(doc, "outputs");
  if (!json_is_string(json_object_get(doc, "method")) ||
      !json_is_number(json_object_get(doc, "h")) ||
      !json_is_number(json_object_get(doc, "t_end")) ||
      !json_is_integer(json_object_get(doc, "workers")) ||
      !number_or_null(json_object_get(doc, "wall_s")) || !json_is_array(outs))
    return 0;
  if (serial && json_array_size(outs) != (size_t)compare_noutputs(serial))
    return 0;
  for (size_t i = 0; i < json_array_size(outs); i++) {
    json_t *o = json_array_get(outs, i);
    const char *name = json_string_value(json_object_get(o, "name"));
    if (!name || !number_or_null(json_object_get(o, "final")) ||
        !number_or_null(json_object_get(o, "exact_final")))
      return 0;
    if (serial && strcmp(name, compare_output_name(serial, (int)i)) != 0)
      return 0;
  }
  return 1;
}

/* 1: the two files hold the same bytes; 0: they differ; -1: one cannot be
 * read. */
static int same_bytes(const char *a, const char *b) {
  errno = 0;
  FILE *fa = fopen(a, "rb"), *fb = fopen(b, "rb");
  int same = fa && fb ? 1 : -1;
  static char ba[65536], bb[65536];
  while (same == 1) {
    size_t na = fread(ba, 1, sizeof ba, fa), nb = fread(bb, 1, sizeof bb, fb);
    if (na != nb || memcmp(ba, bb, na) != 0)
      same = 0;
    else if (na == 0)
      break;
  }
  if (same >= 0 && (ferror(fa) || ferror(fb)))
    same = -1;
  if (fa)
    fclose(fa);
  if (fb)
    fclose(fb);
  return same;
}

/* Reads the summary of a run that succeeded and compares its CSV with
 * serial's of the same precision. */
static int take_result(compare_state *c, compare_run *r, const child_cmd *k) {
  json_error_t jerr;
  /* Serial ran first in every precision: the others have it to match. */
  int is_serial = r->lane == &c->lanes[0];
  const compare_run *serial = is_serial ? NULL : compare_serial_of(c, r->prec);
  if (!is_serial && !serial)
    return CLI_FAILED;
  r->doc = json_load_file(k->json, 0, &jerr);
  if (!r->doc || !summary_ok(r->doc, serial)) {
    fprintf(stderr, "decosim: error: the %s run (%s) wrote a summary compare cannot read%s%s\n",
            r->lane->name, c->prec[r->prec], r->doc ? "" : ": ", r->doc ? "" : jerr.text);
    print_command(k);
    return CLI_FAILED;
  }
  relay_warnings(c, k->log);
  if (is_serial) {
    r->identical = 1;
    return CLI_OK;
  }
  child_cmd sk;
  if (!build_cmd(c, serial, &sk))
    return CLI_FAILED;
  int same = same_bytes(sk.csv, k->csv);
  if (same < 0) {
    fprintf(stderr, "decosim: error: cannot read the CSV of the %s run (%s) or of serial's: %s\n",
            r->lane->name, c->prec[r->prec], strerror(errno ? errno : EIO));
    return CLI_FAILED;
  }
  r->identical = same;
  return CLI_OK;
}

static int run_one(compare_state *c, compare_run *r) {
  child_cmd k;
  if (!build_cmd(c, r, &k)) {
    fprintf(stderr, "decosim: error: the temporary directory's path is too long: %s\n", c->dir);
    return CLI_FAILED;
  }
  int code = 0, end = child_run(k.argv, k.log, &code);
  static const char *const slots[] = {"not enough slots", NULL};
  if (end == CHILD_EXITED && code != 0 && r->lane->mpi && !r->lane->oversubscribe &&
      mentions(k.log, slots)) {
    /* Open MPI counts cores, not the hardware threads that sysconf counts:
     * on a machine with two threads a core it may still want the flag. */
    r->lane->oversubscribe = 1;
    unlink(k.log);
    if (!build_cmd(c, r, &k))
      return CLI_FAILED;
    end = child_run(k.argv, k.log, &code);
  }
  if (end == CHILD_INTERRUPTED)
    return CLI_INTERRUPT;
  if (end != CHILD_EXITED || code != 0)
    return run_failed(c, r, &k, end, code);
  return take_result(c, r, &k);
}

/* Per precision, serial first, then every other backend. */
int compare_run_all(compare_state *c) {
  for (int q = 0; q < c->nprec; q++)
    for (int i = 0; i < c->nlanes; i++) {
      if (c->lanes[i].skip)
        continue;
      if (cli_signal_caught())
        return CLI_INTERRUPT;
      compare_run *r = &c->runs[c->nruns];
      memset(r, 0, sizeof *r);
      r->lane = &c->lanes[i];
      r->prec = q;
      int rc = run_one(c, r);
      if (rc == CLI_CONTINUE)
        continue; /* the backend refused it: skipped, with its reason */
      c->nruns++;
      if (rc != CLI_OK)
        return rc;
    }
  return CLI_OK;
}
