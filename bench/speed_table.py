"""Markdown table of bench/bench_speed.sh: python3 bench/speed_table.py TIME.tsv [CALLGRIND_DUMPS...]

TIME.tsv is `bench_speed time` output (one line per library, row and size); the
callgrind dumps are those of `bench_speed count` (each named "LIB|ROW|NP|NF|SCENES" by
its trigger). Prints, per row and size, the median CPU time and the instructions per
solve of the new library and the baseline, their ratios, the workspace and the largest
relative output difference between the two libraries on the same scenes; then the
fitted log-log slope of time (and instructions) against np from 10^2 up. Standard
library only."""
import math
import re
import sys


def read_times(path):
    out = {}
    with open(path) as f:
        header = f.readline().rstrip("\n").split("\t")
        for line in f:
            rec = dict(zip(header, line.rstrip("\n").split("\t")))
            out[(rec["lib"], rec["row"], int(rec["np"]))] = rec
    return out


def read_counts(paths):
    out = {}
    for p in paths:
        name = total = None
        with open(p, errors="replace") as f:
            for line in f:
                if line.startswith("desc: Trigger: Client Request: "):
                    name = line.split("Client Request: ", 1)[1].strip()
                elif line.startswith("summary:") or line.startswith("totals:"):
                    total = int(line.split()[1])
        if name and total is not None and "|" in name:
            lib, row, np_, _nf, scenes = name.split("|")
            if int(scenes) > 0:
                out[(lib, row, int(np_))] = total / int(scenes)
    return out


def fmt_us(v):
    if v is None:
        return "-"
    return f"{v:.0f}" if v >= 100 else f"{v:.1f}"


def fmt_n(v):
    if v is None:
        return "-"
    for unit, s in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if v >= unit:
            return f"{v / unit:.3g}{s}"
    return f"{v:.0f}"


def slope(points):
    pts = [(math.log(n), math.log(v)) for n, v in points if v and v > 0 and n >= 100]
    if len(pts) < 2:
        return None
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx


def num(rec, key):
    if rec is None or rec.get(key, "-") == "-":
        return None
    return float(rec[key])


def main():
    times = read_times(sys.argv[1])
    counts = read_counts(sys.argv[2:])
    rows = []
    for (lib, row, np_) in times:
        if (row, np_) not in rows:
            rows.append((row, np_))
    print("| row | np x nf | CPU us (median) | base CPU us | ratio | instructions | base instructions"
          " | ratio | workspace bytes | bytes / point | ok | max rel. diff to base |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    by_row = {}
    for row, np_ in rows:
        new = times.get(("new", row, np_))
        base = times.get(("base", row, np_))
        t_new, t_base = num(new, "cpu_us"), num(base, "cpu_us")
        c_new, c_base = counts.get(("new", row, np_)), counts.get(("base", row, np_))
        ws = num(new, "bytes")
        by_row.setdefault(row, []).append((np_, t_new, c_new))
        ratio = f"{t_new / t_base:.2f}" if t_new and t_base else "-"
        cratio = f"{c_new / c_base:.2f}" if c_new and c_base else "-"
        diff = base.get("max_rel_diff", "-") if base and t_base else "-"
        ok = f"{new['ok']}/{new['scenes']}" if new and new["scenes"] != "0" else "-"
        print(f"| {row} | {np_} x {new['nf'] if new else 8} | {fmt_us(t_new)} | {fmt_us(t_base)} | {ratio} | "
              f"{fmt_n(c_new)} | {fmt_n(c_base)} | {cratio} | {fmt_n(ws) if ws else '-'} | "
              f"{ws / np_:.0f} | {ok} | {diff} |" if ws else
              f"| {row} | {np_} x 8 | - | {fmt_us(t_base)} | - | - | {fmt_n(c_base)} | - | - | - | - | - |")
    print()
    print("Fitted log-log slope against np (10^2 and up; 1 = linear):")
    print()
    print("| row | slope of CPU time | sizes | slope of instructions | sizes |")
    print("|---|---|---|---|---|")
    for row, pts in by_row.items():
        st = slope([(n, t) for n, t, _ in pts])
        sc = slope([(n, c) for n, _, c in pts])
        nt = [n for n, t, _ in pts if t and n >= 100]
        nc = [n for n, _, c in pts if c and n >= 100]
        span = lambda ns: f"{min(ns)}-{max(ns)}" if ns else "-"
        print(f"| {row} | {st:.2f} | {span(nt)} | " if st is not None else f"| {row} | - | - | ", end="")
        print(f"{sc:.2f} | {span(nc)} |" if sc is not None else "- | - |")


if __name__ == "__main__":
    main()
