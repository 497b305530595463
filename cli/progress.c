/* The progress line on a terminal (cli.h, cli_progress_*).
 *
 * A thread wakes every 100 ms and, from 1 s after the start, rewrites one
 * line of standard error with the phase the library is in (the watch's
 * phase, cli/signals.c) and, where the phase knows its fraction (the
 * watch's permille: the reference's samples, the run's samples), the
 * percentage and the time left at the rate so far in that phase.  It reads
 * only the watch and the clock, never the context.  Every diagnostic
 * printed meanwhile first clears the line under the same lock
 * (cli_progress_clear, diag.h's diag_before_print), so that a warning never
 * lands in the middle of it; the next tick draws it again below. */
#include "cli.h"
#include "diag.h"

#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#define TICK_NS 100000000L
#define FIRST_S 1.0

static struct {
  pthread_t thread;
  pthread_mutex_t mu;
  int running, stop, shown;
  double start, phase_start;
  int phase;
} pr = {.mu = PTHREAD_MUTEX_INITIALIZER};

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Under the lock: the line without its old text. */
static void clear_locked(void) {
  if (!pr.shown) return;
  fputs("\r\033[K", stderr);
  fflush(stderr);
  pr.shown = 0;
}

void cli_progress_clear(void) {
  if (!pr.running) return;
  pthread_mutex_lock(&pr.mu);
  clear_locked();
  pthread_mutex_unlock(&pr.mu);
}

static void draw(double t) {
  deco_watch *w = cli_watch();
  int phase = (int)w->phase, pm = (int)w->permille;
  if (phase != pr.phase) {
    pr.phase = phase;
    pr.phase_start = t;
  }
  if (phase == DECO_PHASE_IDLE) {
    clear_locked();
    return;
  }
  char line[160];
  double in_phase = t - pr.phase_start;
  if (pm > 0 && pm <= 1000) {
    double f = pm / 1000.0, left = in_phase * (1.0 - f) / f;
    snprintf(line, sizeof line, "decosim: %s %5.1f %% (%.0f s left)", deco_phase_name(phase),
             100.0 * f, left);
  } else {
    snprintf(line, sizeof line, "decosim: %s (%.0f s)", deco_phase_name(phase), in_phase);
  }
  fprintf(stderr, "\r%s\033[K", line);
  fflush(stderr);
  pr.shown = 1;
}

static void *loop(void *arg) {
  (void)arg;
  struct timespec tick = {0, TICK_NS};
  for (;;) {
    nanosleep(&tick, NULL);
    pthread_mutex_lock(&pr.mu);
    if (pr.stop) {
      pthread_mutex_unlock(&pr.mu);
      return NULL;
    }
    double t = now_s();
    if (t - pr.start >= FIRST_S) draw(t);
    pthread_mutex_unlock(&pr.mu);
  }
}

int cli_progress_wanted(int forced, int quiet, int mpi) {
  if (quiet) return 0;
  if (forced) return 1;
  /* Under mpirun stderr is never a terminal (Open MPI 4.1 gives stdout a
   * pty, not stderr): rank 0 decides from stdout. */
  return isatty(STDERR_FILENO) || (mpi && isatty(STDOUT_FILENO));
}

void cli_progress_start(void) {
  if (pr.running) return;
  pr.start = now_s();
  pr.phase = -1;
  pr.stop = 0;
  pr.shown = 0;
  /* The signals stay the main thread's (its handlers and polls). */
  sigset_t all, old;
  sigfillset(&all);
  pthread_sigmask(SIG_BLOCK, &all, &old);
  if (pthread_create(&pr.thread, NULL, loop, NULL) == 0) pr.running = 1;
  pthread_sigmask(SIG_SETMASK, &old, NULL);
  if (pr.running) diag_before_print = cli_progress_clear;
}

void cli_progress_stop(void) {
  if (!pr.running) return;
  pthread_mutex_lock(&pr.mu);
  pr.stop = 1;
  clear_locked();
  pthread_mutex_unlock(&pr.mu);
  pthread_join(pr.thread, NULL);
  pr.running = 0;
  diag_before_print = NULL;
}
