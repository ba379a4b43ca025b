"""Prints the largest modules, classes and functions (lines, decorators excluded) under src/, and the imports
that cross the ROS package's layers against the rule (``launch/`` takes nothing from ``nodes/`` or ``hardware/``
but through ``msbs_ros.process``).

Usage: python test/bench/code_size.py [--top N] [ROOT]

Targets (issue "A house a newcomer can live in"): no class over 300 lines and no function over 60 lines in
``src/msbs_ros``; no crossing import.
"""
from __future__ import annotations

import argparse
import ast
from pathlib import Path


def definitions(path: Path, kinds: tuple[type, ...]):
    """(lines, qualified name) of every definition of ``kinds`` (functions and methods, or classes) in ``path``."""
    tree = ast.parse(path.read_text())
    out = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = f'{prefix}{child.name}'
                if isinstance(child, kinds):
                    out.append((child.end_lineno - child.lineno + 1, name))
                visit(child, name + '.')
    visit(tree, '')
    return out


def functions(path: Path):
    return definitions(path, (ast.FunctionDef, ast.AsyncFunctionDef))


def classes(path: Path):
    return definitions(path, (ast.ClassDef,))


#: (importing folder, imported prefixes it must not take from)
LAYER_RULES = (('msbs_ros/msbs_ros/launch/', ('msbs_ros.nodes', 'msbs_ros.hardware')),)


def crossing_imports(root: Path, files) -> list[str]:
    """'file:line imports module' for every import against :data:`LAYER_RULES` (at any depth of the file)."""
    out = []
    for p in files:
        rel = str(p.relative_to(root))
        banned = [b for folder, prefixes in LAYER_RULES if rel.startswith(folder) for b in prefixes]
        if not banned:
            continue
        for node in ast.walk(ast.parse(p.read_text())):
            names = [node.module or ''] if isinstance(node, ast.ImportFrom) else \
                [a.name for a in node.names] if isinstance(node, ast.Import) else []
            for name in names:
                if any(name == b or name.startswith(b + '.') for b in banned):
                    out.append(f'{rel}:{node.lineno} imports {name}')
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
    kinds = sorted(((n, f'{p.relative_to(root)}:{name}') for p in files for n, name in classes(p)), reverse=True)
    for package in sorted({p.parts[0] for _, p in sizes}):
        mine = [(n, p) for n, p in sizes if p.parts[0] == package]
        print(f'{package}: {len(mine)} modules, {sum(n for n, _ in mine)} lines; largest:')
        for n, p in mine[:args.top]:
            print(f'  {n:5d}  {p}')
        print(f'{package}: longest functions:')
        for n, name in [f for f in funcs if f[1].startswith(package + '/')][:args.top]:
            print(f'  {n:5d}  {name}')
        print(f'{package}: largest classes:')
        for n, name in [c for c in kinds if c[1].startswith(package + '/')][:args.top]:
            print(f'  {n:5d}  {name}')
    crossing = crossing_imports(root, files)
    print(f'imports across the layers (launch/ from nodes/ or hardware/): {len(crossing)}')
    for line in crossing:
        print(f'  {line}')


if __name__ == '__main__':
    main()
