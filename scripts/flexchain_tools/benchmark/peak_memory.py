"""Run a command and write the peak resident set (kB) of its largest process to a file.

  python -m flexchain_tools.benchmark.peak_memory RESULT_FILE COMMAND [ARG ...]

The exit code is the command's. Linux gives a reaped child's ru_maxrss as the largest of it and
of the descendants it waited for (under mpirun: the largest rank). A process also inherits, at
exec, the peak of the process that forked it, so the measuring parent must be small: this module
imports nothing but os and sys (a floor of about 10 MB), unlike the bench driver with pandas.
"""
import os
import sys


def main(argv) -> int:
    if len(argv) < 2:
        print("usage: python -m flexchain_tools.benchmark.peak_memory RESULT_FILE COMMAND "
              "[ARG ...]", file=sys.stderr)
        return 2
    result_file, command = argv[0], argv[1:]
    pid = os.posix_spawnp(command[0], command, os.environ)
    _, status, usage = os.wait4(pid, 0)
    with open(result_file, "w") as out:
        out.write(f"{usage.ru_maxrss}\n")
    return os.waitstatus_to_exitcode(status)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
