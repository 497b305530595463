/* Running programs as child processes for a command (`compare` runs
 * `decosim run` once per backend and precision): this binary's own path, a
 * program found on PATH, a private temporary directory, and a child that is
 * waited for while the signal flag is polled.  POSIX only: posix_spawn, never
 * system() or a shell, so that no argument is ever reparsed.
 *
 * Internal to cli/. */
#ifndef DECO_CLI_CHILD_H
#define DECO_CLI_CHILD_H

#include <stddef.h>

/* The absolute path of the running binary, from the /proc/self/exe link
 * (never PATH: the program that runs must be this one).  Returns 0, or an
 * errno value: ENOENT when the binary was removed or replaced while it runs
 * (the link then names a "... (deleted)" file), ENAMETOOLONG when it does not
 * fit in size bytes. */
int child_self_exe(char *buf, size_t size);

/* The first executable regular file called name in the directories of PATH
 * (an empty entry is the current directory; no PATH: the system's default
 * path, confstr(_CS_PATH)).  Returns 1 with its path in buf, 0 when there is
 * none. */
int child_find_on_path(const char *name, char *buf, size_t size);

/* Makes a new directory, mode 0700, under $TMPDIR (when set and not empty)
 * or /tmp, named decosim-TAG-XXXXXX; its path goes to buf.  Returns 0 or an
 * errno value. */
int child_tmpdir_make(const char *tag, char *buf, size_t size);

/* Removes dir and every entry in it (and in its subdirectories, one level
 * down: a child's leftovers).  Returns 0, or the errno value of the first
 * failure (the rest is still tried). */
int child_tmpdir_remove(const char *dir);

/* How a child ended. */
enum child_end {
  CHILD_EXITED = 0,      /* *code: its exit status */
  CHILD_SIGNALLED = 1,   /* *code: the signal that ended it */
  CHILD_INTERRUPTED = 2, /* this process caught a signal: the child's group was killed */
  CHILD_NOT_STARTED = 3  /* *code: the errno value of posix_spawn or of opening log */
};

/* Runs argv (argv[0] a path; NULL-terminated) with this environment, standard
 * input from /dev/null and standard output and error appended to the file
 * log (created, mode 0600), in a process group of its own, so that a signal
 * meant for this process does not reach it unasked and the whole group can
 * be ended at once.  Waits for it, polling cli_signal_caught() every 10 ms;
 * on a signal the group gets SIGTERM, then SIGKILL after 5 s.  Returns an
 * enum child_end. */
int child_run(char *const argv[], const char *log, int *code);

/* The last lines of the file at path, at most max_lines and max_bytes
 * (cut at a line start), into buf (NUL-terminated); "" when it cannot be
 * read. */
void child_tail(const char *path, int max_lines, char *buf, size_t size);

#endif
