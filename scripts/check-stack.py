#!/usr/bin/env python3
"""make check-stack: the stack and static-data contract of src/, from the
compiler's own reports of a build with -fstack-usage -fcallgraph-info=su.

  1. every frame has a size the compiler bounds (no VLA, no alloca);
  2. no recursion: the call graph has no cycle (an indirect call may reach
     every callback, a function no one calls directly that is not a public
     entry point, of the files from which the calling function is reached);
  3. the deepest call chain from a public entry point, summed over the
     library's own frames (LAPACK, BLAS and libm frames come on top), and the
     largest frame stay within the bounds given;
  4. no object has writable static data (.data, .bss, .tdata, .tbss of
     non-zero size; .data.rel.ro is read-only after relocation).

A bounded re-entry (a library function calling a public entry point with
options that turn off the branch that led there) is listed with its reason
in scripts/check-stack-reentry.txt: such a call goes to a copy of the callee
without that branch; any other cycle fails.

Usage: check-stack.py OBJDIR CHAIN_BOUND FRAME_BOUND [--report FILE]
OBJDIR holds the .o, .su and .ci files; the report lists every function.
"""
import glob
import os
import re
import subprocess
import sys

NODE = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"(.*)\}')
EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
INDIRECT = "__indirect_call"


def read_graph(objdir):
    frames, external, edges = {}, set(), {}
    for ci in sorted(glob.glob(os.path.join(objdir, "**", "*.ci"), recursive=True)):
        for line in open(ci):
            m = NODE.match(line)
            if m:
                title, label, rest = m.groups()
                b = re.search(r"\\n(\d+) bytes \(([\w,]+)\)", label)
                if b:
                    frames[title] = (int(b.group(1)), b.group(2), label.split("\\n")[1])
                elif title != INDIRECT:
                    external.add(title)
                continue
            m = EDGE.match(line)
            if m:
                edges.setdefault(m.group(1), []).append(m.group(2))
    external -= set(frames)
    return frames, external, edges


def resolve_indirect(frames, edges):
    """An indirect call (a callback: the refine engine's problem, the sort's
    comparison) in F may reach every internal root (a function no one calls
    directly that is not a public entry point) defined in a file from which
    F is reached: callbacks are passed down by their callers."""
    called = {t for ts in edges.values() for t in ts}
    callbacks = sorted(f for f in frames if f not in called and not short(f).startswith("subsfm_"))
    callers = {}
    for f, ts in edges.items():
        for t in ts:
            callers.setdefault(t, set()).add(f)
    graph = {}
    for f in frames:
        out = [t for t in edges.get(f, []) if t in frames]
        if INDIRECT in edges.get(f, []):
            seen, todo = {f}, [f]
            while todo:
                for c in callers.get(todo.pop(), ()):
                    if c not in seen:
                        seen.add(c)
                        todo.append(c)
            files = {frames[g][2].rsplit(":", 2)[0] for g in seen if g in frames}
            out.extend(c for c in callbacks if frames[c][2].rsplit(":", 2)[0] in files)
        graph[f] = sorted(set(out))
    return graph, callbacks


def read_reentries(path):
    """{(caller, callee): {(callee, edge_not_taken)}} from the listed lines."""
    table = {}
    if os.path.exists(path):
        for line in open(path):
            parts = line.split()
            if len(parts) >= 3 and not parts[0].startswith("#"):
                table.setdefault((parts[0], parts[1]), set()).add((parts[1], parts[2]))
    return table


def base(title):
    """The source name of a function (without GCC's .constprop / .part / .isra clones)."""
    return short(title).split(".")[0]


def short(title):
    return title.rsplit(":", 1)[-1]


def deepest(graph, frames, reentries):
    """Longest frame sum along a call chain from each function; raises on a
    cycle. A state is a function and the set of branches turned off by the
    bounded re-entries on the way to it."""
    best, state = {}, {}

    def visit(f, off, path):
        key = (f, off)
        if state.get(key) == 1:
            cycle = [p for p, _ in path[[k for k in path].index(key):]] + [f]
            raise RecursionError(" -> ".join(short(c) for c in cycle))
        if state.get(key) == 2:
            return best[key]
        state[key] = 1
        path.append(key)
        total, chain = 0, []
        for t in graph[f]:
            if (base(f), base(t)) in off:
                continue
            extra = reentries.get((base(f), base(t)))
            s_, c = visit(t, off | frozenset(extra) if extra else off, path)
            if s_ > total:
                total, chain = s_, c
        path.pop()
        state[key] = 2
        best[key] = (frames[f][0] + total, [f] + chain)
        return best[key]

    for f in sorted(frames):
        visit(f, frozenset(), [])
    return {f: v for (f, off), v in best.items() if not off}


def writable_statics(objdir):
    bad = []
    for o in sorted(glob.glob(os.path.join(objdir, "**", "*.o"), recursive=True)):
        out = subprocess.run(["size", "-A", o], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            parts = line.split()
            if len(parts) >= 2 and re.match(r"^\.(data|bss|tdata|tbss)(\.|$)", parts[0]) \
                    and not parts[0].startswith(".data.rel.ro") and parts[1] != "0":
                bad.append("%s: %s %s bytes" % (os.path.relpath(o, objdir), parts[0], parts[1]))
    return bad


def main():
    objdir, chain_bound, frame_bound = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    report = sys.argv[5] if len(sys.argv) > 5 and sys.argv[4] == "--report" else None
    frames, external, edges = read_graph(objdir)
    if not frames:
        print("check-stack: FAIL: no call-graph files in %s" % objdir)
        return 1
    fail = 0
    # "dynamic,bounded": the compiler knows the bound it reports (stack realignment)
    dynamic = [f for f, (b, kind, _) in frames.items() if kind not in ("static", "dynamic,bounded")]
    if dynamic:
        print("check-stack: FAIL: frames of dynamic size: " + ", ".join(short(f) for f in dynamic))
        fail = 1
    graph, callbacks = resolve_indirect(frames, edges)
    reentries = read_reentries(os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                            "check-stack-reentry.txt"))
    try:
        best = deepest(graph, frames, reentries)
        print("check-stack: ok: no recursion (%d functions; indirect calls may reach %d callbacks; "
              "%d bounded re-entries listed in scripts/check-stack-reentry.txt)" % (len(frames), len(callbacks), len(reentries)))
    except RecursionError as e:
        print("check-stack: FAIL: recursion: %s" % e)
        return 1
    entries = sorted((f for f in frames if short(f).startswith("subsfm_")),
                     key=lambda f: -best[f][0])
    top, chain = best[entries[0]]
    largest = max(frames, key=lambda f: frames[f][0])
    if report:
        with open(report, "w") as r:
            r.write("# subsfm stack usage (-fstack-usage, this build's flags): frame bytes of every\n"
                    "# function, then the deepest chain of each public entry point (library\n"
                    "# frames only; LAPACK, BLAS and libm frames come on top)\n")
            for f in sorted(frames, key=lambda f: (-frames[f][0], short(f))):
                r.write("%7d  %-40s %s\n" % (frames[f][0], short(f), frames[f][2]))
            r.write("\n# deepest chain per entry point\n")
            for f in entries:
                r.write("%7d  %s: %s\n" % (best[f][0], short(f),
                                           " > ".join(short(c) for c in best[f][1])))
            r.write("\n# external functions called: %s\n" % " ".join(sorted(external)))
    print("check-stack: largest frame %d bytes (%s); deepest chain %d bytes: %s"
          % (frames[largest][0], short(largest), top, " > ".join(short(c) for c in chain)))
    if top > chain_bound or frames[largest][0] > frame_bound:
        print("check-stack: FAIL: above the bounds (chain %d, frame %d bytes)" % (chain_bound, frame_bound))
        fail = 1
    else:
        print("check-stack: ok: within the bounds (chain %d, frame %d bytes)" % (chain_bound, frame_bound))
    bad = writable_statics(objdir)
    if bad:
        print("check-stack: FAIL: writable static data:\n  " + "\n  ".join(bad))
        fail = 1
    else:
        print("check-stack: ok: no object has writable static data (.data, .bss, TLS)")
    return fail


if __name__ == "__main__":
    sys.exit(main())
