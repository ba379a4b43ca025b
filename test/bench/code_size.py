"""Prints the largest modules (lines) and the longest functions (lines, decorators excluded) under src/.

Usage: python test/bench/code_size.py [--top N] [ROOT]
"""
from __future__ import annotations

import argparse
import ast
from pathlib import Path


def functions(path: Path):
    """(lines, qualified name) of every function and method in ``path``."""
    tree = ast.parse(path.read_text())
    out = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                name = f'{prefix}{child.name}'
                out.append((child.end_lineno - child.lineno + 1, name))
                visit(child, name + '.')
            elif isinstance(child, ast.ClassDef):
                visit(child, f'{prefix}{child.name}.')
    visit(tree, '')
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('root', nargs='?', default=str(Path(__file__).resolve().parents[2] / 'src'))
    ap.add_argument('--top', type=int, default=5)
    args = ap.parse_args()
    root = Path(args.root)
    files = sorted(p for p in root.rglob('*.py') if 'egg-info' not in str(p))
    sizes = sorted(((len(p.read_text().splitlines()), p.relative_to(root)) for p in files), reverse=True)
    funcs = sorted(((n, f'{p.relative_to(root)}:{name}') for p in files for n, name in functions(p)), reverse=True)
    for package in sorted({p.parts[0] for _, p in sizes}):
        mine = [(n, p) for n, p in sizes if p.parts[0] == package]
        print(f'{package}: {len(mine)} modules, {sum(n for n, _ in mine)} lines; largest:')
        for n, p in mine[:args.top]:
            print(f'  {n:5d}  {p}')
        print(f'{package}: longest functions:')
        for n, name in [f for f in funcs if f[1].startswith(package + '/')][:args.top]:
            print(f'  {n:5d}  {name}')


if __name__ == '__main__':
    main()
