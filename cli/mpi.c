/* The command under mpirun: one process per rank, rank 0 the central node.
 *
 * Every rank parses the same arguments.  Rank 0 reads the model file and
 * sends its text to the others (MPI_Bcast), so that a host without the
 * model still runs; the files a model names (matrices, tables) are read by
 * each rank at the same path.  Each rank then builds the same system.
 * Rank 0 runs the command as without mpirun, its backend sending the run to
 * the computing ranks; those serve it (deco_backend_serve) and exit with the
 * status rank 0 sends at its end.  Only rank 0 prints: the others' standard
 * output and error are discarded.
 *
 * Signals: mpirun, sent SIGINT or SIGTERM, sends SIGTERM to every rank and
 * SIGKILL about a second later (Open MPI 4.1).  A computing rank that died
 * of the SIGTERM at once made mpirun kill rank 0 at once too, before it had
 * cut its partial file; so a computing rank stops computing, waits out
 * that second (cli_mpi_linger) and only then ends by the signal, while rank
 * 0 cleans up and ends by it as without mpirun. */
#include "cli.h"

#include "decosim/exec.h"

#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifdef DECO_HAVE_MPI
#include <mpi.h>
#endif

/* Open MPI (OMPI_COMM_WORLD_SIZE), PMIx and PMI launchers set these. */
int cli_mpi_launched(void) {
  return getenv("OMPI_COMM_WORLD_SIZE") || getenv("PMIX_RANK") || getenv("PMI_RANK");
}

/* This process's rank as the launcher says (0 when not launched). */
int cli_mpi_env_rank(void) {
  const char *e = getenv("OMPI_COMM_WORLD_RANK");
  if (!e) e = getenv("PMIX_RANK");
  if (!e) e = getenv("PMI_RANK");
  return e ? atoi(e) : 0;
}

int cli_mpi_backend(const char *name) {
  return name && (strcmp(name, "mpi") == 0 || strcmp(name, "hybrid") == 0);
}

#ifdef DECO_HAVE_MPI

static int started, model_shared, rank_, size_;

int cli_mpi_start(int *rank, int *size) {
  int provided = 0;
  if (MPI_Init_thread(NULL, NULL, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS) {
    fputs("decosim: error: MPI_Init_thread failed\n", stderr);
    return CLI_FAILED;
  }
  started = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  *rank = rank_;
  *size = size_;
  if (rank_ > 0) {
    /* Only rank 0 prints. */
    if (!freopen("/dev/null", "w", stdout) || !freopen("/dev/null", "w", stderr)) {
      /* Nothing to report to: carry on, printing where we can. */
    }
  }
  if (provided < MPI_THREAD_FUNNELED && rank_ == 0)
    fputs("decosim: warning: this MPI gives no thread support; hybrid threads still only "
          "compute, and only the main thread communicates\n",
          stderr);
  return CLI_CONTINUE;
}

/* Rank 0: len and the bytes, or len = (unsigned long long)-1 when it could
 * not read the model (the others then end with status fail). */
int cli_mpi_share_model(char **buf, size_t *len, int fail) {
  unsigned long long n = fail ? ~0ULL : (unsigned long long)*len;
  MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, 0, MPI_COMM_WORLD);
  model_shared = 1;
  if (n == ~0ULL) return 1;
  if (rank_ > 0) {
    *buf = malloc(n + 1);
    if (!*buf) MPI_Abort(MPI_COMM_WORLD, CLI_FAILED);
    *len = (size_t)n;
  }
  /* In pieces: MPI counts are ints. */
  for (unsigned long long off = 0; off < n;) {
    unsigned long long chunk = n - off > (1ULL << 30) ? (1ULL << 30) : n - off;
    MPI_Bcast(*buf + off, (int)chunk, MPI_CHAR, 0, MPI_COMM_WORLD);
    off += chunk;
  }
  return 0;
}

/* Rank 0 at its end: the model's bytes if they were never sent (the others
 * wait for them), else the exit status to every computing rank; then
 * everyone finalises.  A computing rank passes its own status. */
int cli_mpi_end(int rc) {
  if (!started) return rc;
  /* After a signal the other ranks are gone or going (mpirun sent them
   * SIGTERM too): no message to them and no MPI_Finalize, which would wait
   * for them; main re-raises the signal. */
  if (cli_signal_caught()) return rc;
  if (rank_ == 0) {
    if (!model_shared) {
      size_t none = 0;
      char *nobuf = NULL;
      cli_mpi_share_model(&nobuf, &none, 1);
    } else {
      deco_backend_release(rc);
    }
  }
  MPI_Finalize();
  started = 0;
  return rc;
}

void cli_mpi_linger(void) {
  for (int i = 0; i < 20; i++) {
    struct timespec ts = {0, 100000000L};
    nanosleep(&ts, NULL);
  }
}

#else

void cli_mpi_linger(void) {}

int cli_mpi_start(int *rank, int *size) {
  *rank = 0;
  *size = 1;
  return cli_usage_error("this decosim is built without MPI (--backend mpi, hybrid)");
}
int cli_mpi_share_model(char **buf, size_t *len, int fail) {
  (void)buf;
  (void)len;
  return fail;
}
int cli_mpi_end(int rc) { return rc; }

#endif
