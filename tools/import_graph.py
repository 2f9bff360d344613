"""Sub-package import graph of ghvppc (function-level imports included): edges and cycles.

Usage: ``python tools/import_graph.py [-v]`` (needs ``grimp``, installed with import-linter).
Counts directed edges between the top-level sub-packages/modules of ``ghvppc`` and the
strongly connected components (package cycles) among them.
"""

from __future__ import annotations

import sys

import grimp


def package_graph() -> dict[str, set[str]]:
    g = grimp.build_graph("ghvppc", cache_dir=None)
    top: dict[str, set[str]] = {}
    for mod in g.modules:
        parts = mod.split(".")
        if len(parts) < 2:
            continue
        a = parts[1]
        top.setdefault(a, set())
        for imp in g.find_modules_directly_imported_by(mod):
            ip = imp.split(".")
            if len(ip) >= 2 and ip[0] == "ghvppc" and ip[1] != a:
                top[a].add(ip[1])
    return top


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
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

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def main() -> None:
    edges = package_graph()
    n = sum(len(v) for v in edges.values())
    cyc = cycles(edges)
    print(f"package edges: {n}")
    print(f"cyclic components: {len(cyc)}")
    for c in cyc:
        print("  cycle:", " <-> ".join(c))
    if "-v" in sys.argv:
        for a in sorted(edges):
            print(f"{a} -> {', '.join(sorted(edges[a]))}")


if __name__ == "__main__":
    main()
