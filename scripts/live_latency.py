#!/usr/bin/env python3
"""Key-to-screen latency of `magcal live` while a pseudo-terminal feeds it Raw: lines.

Usage: scripts/live_latency.py build/magcal [--rates 0,1000] [--presses 20]

For each feed rate (sample lines per second; 0 = nothing sent, the baseline) the script starts
`magcal live` on the slave side of a pseudo-terminal (through a symbolic link in a temporary
folder) inside its own tmux server, feeds the master at that rate from a thread (Raw: lines
followed by the Uni: line Adafruit's example prints, a tumble under a known calibration), and
presses `r` (reset) again and again: each press shows "reset (N)" on the screen, and the time from
tmux send-keys until capture-pane shows it is one latency. It also reads the samples per second
the screen shows. Prints the median and the 90th percentile per rate and their ratio to the
baseline. Nothing is written outside the temporary folder.
"""
import math
import os
import pty
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import tty


def lines(i, n=2000):
    z = 1.0 - 2.0 * ((i % n) + 0.5) / n
    r = math.sqrt(1 - z * z)
    a = math.pi * (3.0 - math.sqrt(5.0)) * i
    m = (12 + 48 * r * math.cos(a), -30 + 46 * r * math.sin(a), 20 + 50 * z)
    c = [round(v * 10) for v in m]
    return ("Raw:12,-40,8190,3,-2,1,%d,%d,%d\r\nUni:0.01,-0.05,9.80,0.0031,-0.0022,0.0011,"
            "%.2f,%.2f,%.2f\r\n" % (c[0], c[1], c[2], m[0], m[1], m[2])).encode()


def feed(master, rate, stop):
    if rate <= 0:
        return
    t0 = time.monotonic()
    i = 0
    while not stop.is_set():
        due = int((time.monotonic() - t0) * rate)
        chunk = b"".join(lines(k) for k in range(i, due))
        i = due
        if chunk:
            os.write(master, chunk)
        time.sleep(0.005)


def run(exe, rate, presses):
    tmp = tempfile.mkdtemp(prefix="magcal_live_latency_")
    sock = os.path.join(tmp, "tmux.sock")
    master, slave = pty.openpty()
    tty.setraw(slave)
    port = os.path.join(tmp, "port")
    os.symlink(os.ttyname(slave), port)
    tmux = ["tmux", "-S", sock, "-f", "/dev/null"]
    cmd = "'%s' live '%s' -o '%s/cal.json' --autosave '%s/auto.json'" % (exe, port, tmp, tmp)
    subprocess.run(tmux + ["new-session", "-d", "-x", "132", "-y", "45", cmd], check=True)
    stop = threading.Event()
    th = threading.Thread(target=feed, args=(master, rate, stop), daemon=True)
    th.start()

    def pane():
        return subprocess.run(tmux + ["capture-pane", "-p"], capture_output=True,
                              text=True).stdout

    time.sleep(2.0)
    latencies, shown_rates = [], []
    for k in range(1, presses + 1):
        t0 = time.monotonic()
        subprocess.run(tmux + ["send-keys", "r"], check=True)
        while True:
            text = pane()
            if "reset (%d)" % k in text:
                latencies.append(time.monotonic() - t0)
                break
            if time.monotonic() - t0 > 5:
                latencies.append(float("inf"))
                break
        time.sleep(0.3)
        for word in pane().split("samples/s")[0].split()[-1:]:
            try:
                shown_rates.append(float(word))
            except ValueError:
                pass
    stop.set()
    th.join()
    subprocess.run(tmux + ["send-keys", "q"])
    time.sleep(0.5)
    subprocess.run(tmux + ["kill-server"], capture_output=True)
    os.close(master)
    os.close(slave)
    return latencies, shown_rates


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    exe = os.path.abspath(sys.argv[1])
    rates, presses = [0, 1000], 20
    args = sys.argv[2:]
    while args:
        if args[0] == "--rates":
            rates = [float(x) for x in args[1].split(",")]
        elif args[0] == "--presses":
            presses = int(args[1])
        args = args[2:]
    base = None
    for rate in rates:
        lat, shown = run(exe, rate, presses)
        lat.sort()
        med = statistics.median(lat)
        p90 = lat[int(0.9 * (len(lat) - 1))]
        base = base or med
        print("feed %6.0f samples/s (a Raw: and a Uni: line each): key-to-screen median %.1f ms, p90 %.1f ms (x%.2f of the "
              "first rate); screen showed %s samples/s (median of %d readings)" %
              (rate, med * 1e3, p90 * 1e3, med / base,
               ("%.0f" % statistics.median(shown)) if shown else "?", len(shown)))


if __name__ == "__main__":
    main()
