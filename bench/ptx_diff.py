#!/usr/bin/env python3
"""Compares the kernels of two PTX files (bench/ptx_of.sh) entry by entry, after register
names, labels and numbers are replaced by placeholders, so that only a change of the code's
shape is left: prints each kernel whose shape differs, with the count of lines that do,
and a summary. --filter REGEX keeps the kernels whose mangled name matches it (say
'team_kernel_devILi1E' for the one-lane passes); --show NAME prints the diff of one.

  python3 bench/ptx_diff.py /tmp/old.ptx /tmp/new.ptx --filter team_kernel_devILi1E

Exit status 0 when every compared kernel has the same shape, 1 when one differs, 2 on bad
input."""
import argparse, difflib, re, sys


def entries(path):
    try:
        text = open(path).read()
    except OSError as e:
        sys.exit(f"ptx_diff: cannot read {path}: {e.strerror}")
    out = {}
    for m in re.finditer(r"^(?:\.visible )?\.entry (\S+?)\(", text, re.M):
        end = text.find("\n}\n", m.start())
        body = text[m.start():end if end >= 0 else len(text)]
        body = re.sub(r"%[a-z]+\d+", "%R", body)
        body = re.sub(r"\$L__\w+", "$L", body)
        body = re.sub(r"0[fd][0-9A-Fa-f]{8,16}", "F", body)
        body = re.sub(r"\b\d+\b", "N", body)
        out[m.group(1)] = body.splitlines()
    if not out:
        sys.exit(f"ptx_diff: {path} holds no .entry (is it PTX?)")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--filter", default="", help="regex on the mangled kernel name")
    ap.add_argument("--show", default="", help="print the diff of the kernel whose name contains this")
    a = ap.parse_args()
    try:
        keep = re.compile(a.filter)
    except re.error as e:
        sys.exit(f"ptx_diff: --filter '{a.filter}': {e}")
    old, new = entries(a.old), entries(a.new)
    names = sorted(k for k in set(old) | set(new) if keep.search(k))
    if not names:
        print(f"ptx_diff: no kernel matches --filter '{a.filter}'", file=sys.stderr)
        return 2
    same = differ = 0
    for k in names:
        if k not in old or k not in new:
            print(f"only in {'new' if k not in old else 'old'}: {k}")
            differ += 1
            continue
        d = [l for l in difflib.unified_diff(old[k], new[k], lineterm="", n=2)]
        n = sum(1 for l in d if l[:1] in "+-" and not l.startswith(("+++", "---")))
        if n:
            differ += 1
            print(f"{n:6d} lines differ ({len(old[k])} -> {len(new[k])}): {k}")
            if a.show and a.show in k:
                print("\n".join(d))
        else:
            same += 1
    print(f"{same} kernels of the same shape, {differ} differ ({len(names)} compared)")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
