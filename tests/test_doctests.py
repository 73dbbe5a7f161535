"""The examples in camcal's docstrings run and print what they show, and
every public function and class has one."""

import doctest
import importlib
import inspect
import pkgutil

import pytest

import camcal

MODULES = ["camcal"] + sorted(f"camcal.{m.name}" for m in pkgutil.iter_modules(camcal.__path__)
                              if m.name != "__main__")
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # examples that write files write them here
    module = importlib.import_module(name)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    for test in doctest.DocTestFinder().find(module, name):
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed (printed above)"


def _public_callables():
    for name in camcal.__all__:
        obj = getattr(camcal, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            yield name, obj


def test_every_public_function_and_class_has_an_example_that_runs():
    finder = doctest.DocTestFinder(recurse=False)
    missing = [name for name, obj in _public_callables()
               if not any(not e.options.get(doctest.SKIP) for t in finder.find(obj, name) for e in t.examples)]
    assert not missing, f"no example that runs in the docstring of: {', '.join(missing)}"


def test_the_examples_are_found():
    """Guards against a run that checks nothing (``python -OO`` strips docstrings)."""
    found = sum(len(t.examples) for name in MODULES
                for t in doctest.DocTestFinder().find(importlib.import_module(name), name))
    assert found > 150


def test_examples_are_run_not_skipped():
    """A skipped line is not checked; only examples that need a user's
    photos may skip, and then every line of them does."""
    for name in MODULES:
        module = importlib.import_module(name)
        for test in doctest.DocTestFinder().find(module, name):
            skips = [doctest.SKIP in e.options and e.options[doctest.SKIP] for e in test.examples]
            assert all(skips) or not any(skips), f"{test.name}: only some lines skip; skip all or none"


def test_the_readme_python_example_runs(tmp_path, monkeypatch, capsys):
    # README.md's "Python" block, as a user pastes it: it calibrates and writes camera.json
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = re.search(r"## Python\n\n```python\n(.*?)```", text, re.S)
    assert block, "README.md has no Python example under '## Python'"
    monkeypatch.chdir(tmp_path)
    exec(compile(block.group(1), "README.md", "exec"), {})
    assert camcal.load(tmp_path / "camera.json").rms < 0.1 and "'fx'" in capsys.readouterr().out
