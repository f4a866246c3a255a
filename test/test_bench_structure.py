# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
make bench's scripts stay readable: every one imports, no function over 60 lines, no file over 600.

The scripts/bench*.py modules are read with `ast` (every function and method, nested ones too,
decorators included) and imported together in a child process, as `python scripts/bench.py`
imports them (scripts/ first on sys.path). Nothing is timed and no bench part runs.
"""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parents[1] / 'scripts'
MAX_FUNCTION_LINES = 60
MAX_FILE_LINES = 600


def bench_modules():
    """Return the paths of scripts/bench*.py."""
    return sorted(SCRIPTS.glob('bench*.py'))


def function_lengths(source):
    """Return (qualified name, first line, lines) of every function of a source, nested too."""
    out = []

    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            name = prefix
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = f'{prefix}{child.name}.'
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = min([child.lineno] + [d.lineno for d in child.decorator_list])
                out.append((name[:-1], first, child.end_lineno - first + 1))
            visit(child, name)
    visit(ast.parse(source), '')
    return out


def too_long(source, limit=MAX_FUNCTION_LINES):
    """Return 'name (line N): L lines' of every function of a source longer than limit."""
    return [f'{name} (line {line}): {lines} lines'
            for name, line, lines in function_lengths(source) if lines > limit]


def padded_function(lines):
    """Return the source of a module whose one function is `lines` lines long, def included."""
    body = ''.join(f'    x{i} = {i}\n' for i in range(lines - 2))
    return f'import os\n\n\ndef f():\n{body}    return os\n'


@pytest.mark.parametrize('path', bench_modules(), ids=lambda p: p.name)
def test_no_bench_function_over_60_lines(path):
    """Every function of every bench module is at most 60 lines long."""
    assert too_long(path.read_text(encoding='utf-8')) == [], path.name


@pytest.mark.parametrize('path', bench_modules(), ids=lambda p: p.name)
def test_no_bench_file_over_600_lines(path):
    """Every bench module is at most 600 lines long."""
    lines = len(path.read_text(encoding='utf-8').splitlines())
    assert lines <= MAX_FILE_LINES, f'{path.name}: {lines} lines'


def test_the_length_rule_counts_a_61_line_function():
    """A function of 61 lines (def to last line) is refused; one of 60 is not; methods count."""
    assert too_long(padded_function(60)) == []
    assert too_long(padded_function(61)) == ['f (line 4): 61 lines']
    method = 'class C:\n' + ''.join('    ' + line + '\n'
                                    for line in padded_function(61).splitlines())
    assert too_long(method) == ['C.f (line 5): 61 lines']
    decorated = padded_function(60).replace('def f', '@staticmethod\ndef f')
    assert too_long(decorated) == ['f (line 4): 61 lines']


def test_every_bench_module_imports():
    """Every bench module imports (as bench.py imports them), and bench.py has its entry point."""
    names = [p.stem for p in bench_modules()]
    assert {'bench', 'bench_stream', 'bench_plans', 'bench_report', 'bench_figures',
            'bench_nodes'} <= set(names)
    code = (f'import sys; sys.path.insert(0, {str(SCRIPTS)!r})\n'
            + ''.join(f'import {name}\n' for name in names)
            + 'assert callable(bench.main)\n'
            + 'print("imported", len(sys.modules))\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith('imported')
