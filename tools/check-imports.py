#!/usr/bin/env python3
"""Import circles between the modules of each Rust crate of the workspace.

Every source file is a module (src/lib.rs or src/main.rs the crate root, src/a.rs and
src/a/mod.rs the module `a`, src/a/b.rs `a::b`). A module depends on another when its code
names it: `crate::a::b::X`, `super::X`, `self::child::X`, or `child::X` for a child it declares
(`mod child;`), in `use` lines or in expressions (comments, strings and inline test modules
are skipped; `mod x;` alone is not a dependency). A path is resolved to the longest module it
names. The script prints each crate's circles (strongly connected components of more than one
module) and exits 1 when there is one.

    tools/check-imports.py                 # every crate of the workspace
    tools/check-imports.py tools/study     # some crates (their folders)
"""

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def crates():
    """The folders of the workspace's crates (those with a Cargo.toml [package] and src/)."""
    for toml in sorted(ROOT.glob("**/Cargo.toml")):
        if any(p in ("target", ".venv", "node_modules") for p in toml.parts):
            continue
        if "[package]" in toml.read_text() and (toml.parent / "src").is_dir():
            yield toml.parent


def module_of(src: Path, f: Path):
    """The module path of source file `f` (a tuple of names; () for the crate root), or None
    for a file that is not a module (a binary's separate root)."""
    rel = f.relative_to(src).with_suffix("")
    parts = list(rel.parts)
    if parts[0] == "bin":
        return None
    if parts[-1] == "mod":
        parts.pop()
    if parts in (["lib"], ["main"]):
        return ()
    return tuple(parts)


def code_of(text: str) -> str:
    """`text` without comments, string literals and inline modules (`mod tests { ... }`: test
    code, whose `super::` is the file's own module)."""
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r'"(\\.|[^"\\])*"', '""', text)
    while (m := re.search(r"\bmod\s+[a-z_0-9]+\s*\{", text)) is not None:
        depth, i = 0, m.end() - 1
        while i < len(text):
            depth += {"{": 1, "}": -1}.get(text[i], 0)
            if depth == 0:
                break
            i += 1
        text = text[: m.start()] + text[i + 1 :]
    return text


def use_paths(code: str):
    """Every path named in the code, brace groups of `use` lines expanded."""
    paths = []
    for m in re.finditer(r"\buse\s+([^;]+);", code):
        paths += expand(m.group(1).replace(" ", "").replace("\n", ""))
    paths += re.findall(r"\b((?:crate|super|self|[a-z_][a-z0-9_]*)(?:::[A-Za-z_][A-Za-z0-9_]*)+)", code)
    return paths


def expand(tree: str):
    """`a::{b, c::{d, e}}` -> a::b, a::c::d, a::c::e."""
    i = tree.find("{")
    if i < 0:
        return [tree]
    prefix, inner = tree[:i], tree[i + 1 : tree.rindex("}")]
    parts, depth, cur = [], 0, ""
    for ch in inner:
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
            continue
        depth += ch == "{"
        depth -= ch == "}"
        cur += ch
    parts.append(cur)
    return [p for part in parts if part for p in expand(prefix + part)]


def resolve(path: str, here: tuple, children: set, modules: set):
    """The module a path names from module `here`, or None (another crate, or not a module)."""
    segs = path.split("::")
    if segs[0] == "crate":
        base, rest = (), segs[1:]
    elif segs[0] == "super":
        base, rest = here[:-1], segs[1:]
        while rest and rest[0] == "super":
            base, rest = base[:-1], rest[1:]
    elif segs[0] == "self":
        base, rest = here, segs[1:]
    elif segs[0] in children:
        base, rest = here, segs
    else:
        return None
    best = base
    for k in range(1, len(rest) + 1):
        cand = base + tuple(rest[:k])
        if cand in modules:
            best = cand
    return best


def circles(graph: dict):
    """Strongly connected components of more than one node (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in graph:
        if v not in index:
            visit(v)
    return out


def check(crate: Path):
    src = crate / "src"
    files = {}
    for f in sorted(src.rglob("*.rs")):
        m = module_of(src, f)
        if m is not None:
            files[m] = code_of(f.read_text())
    modules = set(files)
    graph = {m: set() for m in modules}
    for m, code in files.items():
        children = set(re.findall(r"^\s*(?:pub(?:\([a-z]+\))?\s+)?mod\s+([a-z_0-9]+)\s*;", code, flags=re.M))
        for p in use_paths(code):
            t = resolve(p, m, children, modules)
            if t is not None and t != m and t in modules:
                graph[m].add(t)
    edges = sum(len(v) for v in graph.values())
    return len(modules), edges, circles(graph)


def main():
    targets = [ROOT / a for a in sys.argv[1:]] or list(crates())
    bad = False
    for c in targets:
        n, e, found = check(c)
        name = c.relative_to(ROOT)
        if found:
            bad = True
            for comp in found:
                print(f"{name}: circle between {', '.join('::'.join(m) or '(root)' for m in comp)}")
        else:
            print(f"{name}: {n} modules, {e} dependencies, no circle")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
