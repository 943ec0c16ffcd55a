#!/usr/bin/env python3
"""The house rules anyone can check (issue 23), one check per sub-command:

  functions ROOT   no function over 150 lines in include/, src/, apps/ (pmccabe's line count of
                   each function, its lambdas included; Debian's pmccabe)
  apps ROOT        every apps/ file at most 250 lines, all of apps/ at most 1,000
  detail ROOT      no detail:: name used in apps/, bench/ or examples/ (tests may test the
                   library's internal steps directly)

Each prints what it measured and exits 1 naming every offender.
"""
import pathlib
import re
import subprocess
import sys
import tempfile

MAX_FUNCTION = 150
MAX_APP_FILE = 250
MAX_APPS = 1000


def sources(root, folders, suffixes=(".hpp", ".cpp")):
    for folder in folders:
        for p in sorted((root / folder).rglob("*")):
            if p.suffix in suffixes and p.is_file():
                yield p


# pmccabe does not parse C++17 nested namespace definitions (`namespace a::b {`): it skips or
# merges the functions inside. Each file is measured from a copy with such names joined
# (`namespace a__b {`: the same lines, the same braces).
NESTED = re.compile(r"namespace\s+([A-Za-z_][\w]*(?:::[A-Za-z_]\w*)+)\s*\{")


def measure(path, tmp):
    text = NESTED.sub(lambda m: "namespace " + m.group(1).replace("::", "__") + " {",
                      path.read_text())
    copy = pathlib.Path(tmp) / path.name
    copy.write_text(text)
    out = subprocess.run(["pmccabe", "-v", str(copy)], capture_output=True, text=True,
                         check=False)
    if out.returncode != 0 and not out.stdout:
        return None  # pmccabe could not parse the file
    rows = []
    for line in out.stdout.splitlines():
        cols = line.split("\t")
        if len(cols) < 6 or not cols[4].strip().isdigit():
            continue
        name = cols[5].strip().split(": ", 1)[-1]
        rows.append((int(cols[4]), f"{path}({cols[3].strip()}): {name}"))
    return rows


def functions(root):
    files = list(sources(root, ["include", "src", "apps"]))
    worst, bad, unparsed = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for p in files:
            rows = measure(p, tmp)
            if rows is None:
                unparsed.append(str(p.relative_to(root)))
                continue
            for n, where in rows:
                where = where.replace(str(root) + "/", "")
                worst.append((n, where))
                if n > MAX_FUNCTION:
                    bad.append((n, where))
    worst.sort(reverse=True)
    print(f"functions: {len(worst)} measured in {len(files)} files; the longest:")
    for n, where in worst[:5]:
        print(f"  {n:5d} lines  {where}")
    for n, where in bad:
        print(f"OVER {MAX_FUNCTION}: {n} lines  {where}")
    for f in unparsed:
        print(f"NOT PARSED by pmccabe: {f}")
    return not bad and not unparsed


def apps(root):
    ok, total = True, 0
    for p in sources(root, ["apps"], (".hpp", ".cpp")):
        n = len(p.read_text().splitlines())
        total += n
        flag = ""
        if n > MAX_APP_FILE:
            ok, flag = False, f"  OVER {MAX_APP_FILE}"
        print(f"  {n:5d}  {p.relative_to(root)}{flag}")
    print(f"apps: {total} lines in all (at most {MAX_APPS})")
    if total > MAX_APPS:
        print(f"OVER {MAX_APPS}: apps/ has {total} lines")
        ok = False
    return ok


def detail(root):
    bad = []
    pattern = re.compile(r"\bdetail::")
    for p in sources(root, ["apps", "bench", "examples"], (".hpp", ".cpp", ".h")):
        for i, line in enumerate(p.read_text().splitlines(), 1):
            code = line.split("//", 1)[0]
            if pattern.search(code):
                bad.append(f"{p.relative_to(root)}:{i}: {line.strip()}")
    print(f"detail: {len(bad)} uses of detail:: in apps/, bench/, examples/")
    for b in bad:
        print("  " + b)
    return not bad


def main():
    if len(sys.argv) != 3 or sys.argv[1] not in ("functions", "apps", "detail"):
        print(__doc__)
        return 2
    root = pathlib.Path(sys.argv[2]).resolve()
    return 0 if {"functions": functions, "apps": apps, "detail": detail}[sys.argv[1]](root) else 1


if __name__ == "__main__":
    sys.exit(main())
