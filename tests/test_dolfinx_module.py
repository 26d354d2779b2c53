"""Every DOLFINx call whose signature differs between versions lives in fem_app/_dolfinx.py.

A source scan of the package (comments and strings included: a port greps the same way)
for the calls that changed between DOLFINx 0.5 and later versions: ``Function.vector``
(later ``x.petsc_vec``), raw ``dolfinx.cpp`` and private ``_cpp_object`` / ``_petsc_x``
/ ``._mesh``, dofmap internals (``dofmap.list`` / ``geometry.dofmap`` were adjacency lists,
later 2D arrays; ``dofmap.links``) and the function-space constructors (``FunctionSpace``,
``VectorFunctionSpace``; later ``functionspace``).

Scope: fem_app/ without _dolfinx.py.
"""

import re
from pathlib import Path

import fem_app
from fem_app import _dolfinx

PACKAGE = Path(fem_app.__file__).parent
EXCLUDED = (PACKAGE / "_dolfinx.py",)
PATTERNS = {
    "Function.vector": re.compile(r"\.vector\b(?!\w)"),
    "dolfinx.cpp": re.compile(r"\bdolfinx\.cpp\b|\b_cpp\."),
    "private attribute": re.compile(r"\._cpp_object\b|\._petsc_x\b|\._mesh\b"),
    "dofmap internals": re.compile(r"dofmap\.list\b|geometry\.dofmap\b|dofmap\.links\b|dofmap\.cell_dofs\b"),
    "function-space constructor": re.compile(r"\b(Vector|Tensor)?FunctionSpace\("),
}


def _scanned_files():
    for path in sorted(PACKAGE.rglob("*.py")):
        if any(path == ex or ex in path.parents for ex in EXCLUDED):
            continue
        yield path


def test_version_specific_dolfinx_calls_live_in_the_dolfinx_module():
    files = list(_scanned_files())
    assert any(p.name == "problem.py" for p in files) and len(files) > 20  # the scan sees the package
    hits = [
        f"{path.relative_to(PACKAGE)}:{n}: {name}: {line.strip()}"
        for path in files
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        for name, pattern in PATTERNS.items()
        if pattern.search(line)
    ]
    assert not hits, "version-specific DOLFINx calls outside fem_app/_dolfinx.py:\n" + "\n".join(hits)


def test_the_patterns_find_what_they_are_meant_to_find():
    """The scan is not vacuous: _dolfinx.py itself holds every kind of call it looks for."""
    text = Path(_dolfinx.__file__).read_text(encoding="utf-8")
    for name, pattern in PATTERNS.items():
        assert pattern.search(text), name


def test_each_helper_is_defined_once():
    names = re.findall(r"^(?:def|class) (\w+)", Path(_dolfinx.__file__).read_text(encoding="utf-8"), re.M)
    assert len(names) == len(set(names)), sorted(n for n in set(names) if names.count(n) > 1)


def test_form_compilation_runs_gcc_without_warnings():
    """The JIT parameters every form compilation gets carry -w (gcc's warnings about FFCx's
    generated C would otherwise reach the terminal, past the CLI's logging), on top of the
    optimisation flags."""
    import dolfinx.jit

    args = dolfinx.jit.get_parameters()["cffi_extra_compile_args"]
    assert "-w" in args and "-O2" in args
    assert "-w" in dolfinx.jit.get_parameters({"timeout": 20})["cffi_extra_compile_args"]
