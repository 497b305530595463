/* Child processes of a command (see child.h). */
#include "child.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"

extern char **environ;

/* How long a child's group has to end after SIGTERM before SIGKILL: mpirun
 * forwards the signal to its ranks and waits for them, which takes a moment. */
#define TERM_GRACE_MS 5000
#define POLL_MS 10

int child_self_exe(char *buf, size_t size) {
  ssize_t n = readlink("/proc/self/exe", buf, size);
  if (n < 0)
    return errno;
  if ((size_t)n >= size)
    return ENAMETOOLONG;
  buf[n] = '\0';
  /* A binary replaced (a rebuild) or removed while it runs: the link names
   * the old inode with this suffix, and the path holds another program, or
   * none. */
  static const char deleted[] = " (deleted)";
  size_t dl = sizeof deleted - 1;
  if ((size_t)n > dl && strcmp(buf + n - dl, deleted) == 0)
    return ENOENT;
  return 0;
}

static int is_executable_file(const char *path) {
  struct stat st;
  return stat(path, &st) == 0 && S_ISREG(st.st_mode) && access(path, X_OK) == 0;
}

int child_find_on_path(const char *name, char *buf, size_t size) {
  const char *path = getenv("PATH");
  char fallback[256];
  if (!path) {
    size_t n = confstr(_CS_PATH, fallback, sizeof fallback);
    path = n > 0 && n <= sizeof fallback ? fallback : "/usr/bin:/bin";
  }
  for (const char *p = path;;) {
    const char *colon = strchr(p, ':');
    size_t len = colon ? (size_t)(colon - p) : strlen(p);
    int w = len == 0 ? snprintf(buf, size, "./%s", name)
                     : snprintf(buf, size, "%.*s/%s", (int)len, p, name);
    if (w > 0 && (size_t)w < size && is_executable_file(buf))
      return 1;
    if (!colon)
      return 0;
    p = colon + 1;
  }
}

int child_tmpdir_make(const char *tag, char *buf, size_t size) {
  const char *base = getenv("TMPDIR");
  if (!base || !base[0])
    base = "/tmp";
  int n = snprintf(buf, size, "%s/decosim-%s-XXXXXX", base, tag);
  if (n < 0 || (size_t)n >= size)
    return ENAMETOOLONG;
  return mkdtemp(buf) ? 0 : errno;
}

/* Removes the entries of dir; depth 1 also empties its subdirectories. */
static int remove_entries(const char *dir, int depth) {
  DIR *d = opendir(dir);
  if (!d)
    return errno;
  int first = 0;
  char path[PATH_MAX];
  struct dirent *e;
  while ((e = readdir(d)) != NULL) {
    if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
      continue;
    int n = snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
    if (n < 0 || (size_t)n >= sizeof path) {
      first = first ? first : ENAMETOOLONG;
      continue;
    }
    if (unlink(path) == 0)
      continue;
    if (errno == EISDIR || errno == EPERM) {
      if (depth > 0)
        remove_entries(path, depth - 1);
      if (rmdir(path) == 0)
        continue;
    }
    first = first ? first : errno;
  }
  closedir(d);
  return first;
}

int child_tmpdir_remove(const char *dir) {
  int first = remove_entries(dir, 1);
  if (rmdir(dir) != 0 && !first)
    first = errno;
  return first;
}

static void sleep_ms(long ms) {
  struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
  /* A signal cuts the sleep short (EINTR): the caller polls the flag next. */
  nanosleep(&ts, NULL);
}

/* Waits for pid up to ms milliseconds (ms < 0: for ever); 1 when it ended
 * (its wait status in *ws), 0 when it is still running, -1 on an error of
 * waitpid. */
static int wait_for(pid_t pid, long ms, int *ws, int poll_signal) {
  for (long waited = 0;; waited += POLL_MS) {
    pid_t w = waitpid(pid, ws, WNOHANG);
    if (w == pid)
      return 1;
    if (w < 0 && errno != EINTR)
      return -1;
    if (poll_signal && cli_signal_caught())
      return 0;
    if (ms >= 0 && waited >= ms)
      return 0;
    sleep_ms(POLL_MS);
  }
}

/* Ends the child's whole group (mpirun and the ranks it started, should they
 * share it; mpirun also forwards SIGTERM to them) and reaps the child. */
static void end_group(pid_t pid) {
  int ws;
  kill(-pid, SIGTERM);
  if (wait_for(pid, TERM_GRACE_MS, &ws, 0) == 1)
    return;
  kill(-pid, SIGKILL);
  while (waitpid(pid, &ws, 0) < 0 && errno == EINTR) {
  }
}

/* The spawn attributes: a new process group; SIGPIPE and SIGXFSZ, which
 * decosim ignores for itself, back to their default actions (a program
 * inherits ignored signals across exec); no signal blocked. */
static int spawn_attrs(posix_spawnattr_t *at) {
  sigset_t def, none;
  sigemptyset(&def);
  sigaddset(&def, SIGPIPE);
  sigaddset(&def, SIGXFSZ);
  sigemptyset(&none);
  int err = posix_spawnattr_setsigdefault(at, &def);
  if (!err)
    err = posix_spawnattr_setsigmask(at, &none);
  if (!err)
    err = posix_spawnattr_setpgroup(at, 0);
  if (!err)
    err = posix_spawnattr_setflags(
        at, (short)(POSIX_SPAWN_SETPGROUP | POSIX_SPAWN_SETSIGDEF | POSIX_SPAWN_SETSIGMASK));
  return err;
}

static int spawn_files(posix_spawn_file_actions_t *fa, const char *log) {
  int err = posix_spawn_file_actions_addopen(fa, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  if (!err)
    err = posix_spawn_file_actions_addopen(fa, STDOUT_FILENO, log, O_WRONLY | O_CREAT | O_APPEND,
                                           0600);
  if (!err)
    err = posix_spawn_file_actions_adddup2(fa, STDOUT_FILENO, STDERR_FILENO);
  return err;
}

int child_run(char *const argv[], const char *log, int *code) {
  posix_spawn_file_actions_t fa;
  posix_spawnattr_t at;
  *code = 0;
  int err = posix_spawn_file_actions_init(&fa);
  if (err) {
    *code = err;
    return CHILD_NOT_STARTED;
  }
  err = posix_spawnattr_init(&at);
  if (err) {
    posix_spawn_file_actions_destroy(&fa);
    *code = err;
    return CHILD_NOT_STARTED;
  }
  err = spawn_files(&fa, log);
  if (!err)
    err = spawn_attrs(&at);
  pid_t pid = -1;
  if (!err)
    err = posix_spawn(&pid, argv[0], &fa, &at, argv, environ);
  posix_spawnattr_destroy(&at);
  posix_spawn_file_actions_destroy(&fa);
  if (err) {
    *code = err;
    return CHILD_NOT_STARTED;
  }
  int ws = 0, got = wait_for(pid, -1, &ws, 1);
  if (got == 0) {
    end_group(pid);
    return CHILD_INTERRUPTED;
  }
  if (got < 0) {
    /* Cannot happen for our own child; end it rather than leave it. */
    end_group(pid);
    *code = errno;
    return CHILD_NOT_STARTED;
  }
  if (WIFSIGNALED(ws)) {
    *code = WTERMSIG(ws);
    return CHILD_SIGNALLED;
  }
  *code = WIFEXITED(ws) ? WEXITSTATUS(ws) : 1;
  return CHILD_EXITED;
}

void child_tail(const char *path, int max_lines, char *buf, size_t size) {
  buf[0] = '\0';
  if (size < 2)
    return;
  FILE *f = fopen(path, "rb");
  if (!f)
    return;
  /* The last size - 1 bytes at most, then the last max_lines whole lines of
   * them. */
  long want = (long)(size - 1);
  int cut = 0;
  if (fseek(f, 0, SEEK_END) == 0) {
    long end = ftell(f);
    cut = end > want;
    if (!cut || fseek(f, end - want, SEEK_SET) != 0)
      rewind(f);
  }
  size_t n = fread(buf, 1, size - 1, f);
  fclose(f);
  buf[n] = '\0';
  while (n > 0 && buf[n - 1] == '\n')
    buf[--n] = '\0';
  int lines = 0;
  size_t start = n;
  while (start > 0) {
    if (buf[start - 1] == '\n' && ++lines >= max_lines)
      break;
    start--;
  }
  /* Started inside a line: begin at the next one. */
  if (start == 0 && cut) {
    char *nl = strchr(buf, '\n');
    start = nl ? (size_t)(nl - buf) + 1 : 0;
  }
  memmove(buf, buf + start, n - start + 1);
}
