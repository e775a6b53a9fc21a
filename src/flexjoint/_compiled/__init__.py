"""numba kernels: closed-loop integrators and the compiled PSO (private).

Importing this package loads scipy's BLAS/LAPACK capsules (``scipy.linalg.cython_blas``,
``cython_lapack``) *without* running ``scipy.linalg/__init__``: numba imports those two
modules on its first dispatch in a process (``numba.np.arraymath._check_blas``), and the
package around them costs 0.2-0.4 s of every command's start-up (its array-API layer)
although no kernel here calls scipy. The two extension modules are the same objects a full
``import scipy.linalg`` uses (it finds them in ``sys.modules``); ``scipy.linalg`` itself is
left unimported, so a later ``import scipy.linalg`` runs its ``__init__`` as usual (a
one-shot import hook then sets the two modules as its attributes, as a plain import does;
tests/test_startup_imports.py).
"""


class _ReattachCapsules:
    """Meta-path finder, used once: the real ``scipy.linalg`` gets its ``cython_blas`` /
    ``cython_lapack`` attributes back when it is imported after the preload."""

    def find_spec(self, fullname, path=None, target=None):
        import importlib.util
        import sys

        if fullname != "scipy.linalg":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None:
            return spec
        loader = spec.loader
        exec_module = loader.exec_module

        class _Loader:
            def create_module(self, s):
                return loader.create_module(s)

            def exec_module(self, module):
                exec_module(module)
                for name in ("cython_blas", "cython_lapack"):
                    sub = sys.modules.get(f"scipy.linalg.{name}")
                    if sub is not None and not hasattr(module, name):
                        setattr(module, name, sub)

        spec.loader = _Loader()
        return spec


def _preload_scipy_capsules() -> None:
    import importlib
    import sys
    import types

    if "scipy.linalg" in sys.modules or "numba.np.arraymath" in sys.modules:
        return                      # too late to matter (or already done): nothing to do
    try:
        import scipy
    except ImportError:             # numba then reports its own error where it needs scipy
        return
    spec = importlib.util.find_spec("scipy.linalg")
    if spec is None or not spec.submodule_search_locations:
        return
    shell = types.ModuleType("scipy.linalg")
    shell.__path__ = list(spec.submodule_search_locations)
    had = "linalg" in vars(scipy)
    sys.modules["scipy.linalg"] = shell
    try:
        importlib.import_module("scipy.linalg.cython_blas")
        importlib.import_module("scipy.linalg.cython_lapack")
    except ImportError:
        for name in ("cython_blas", "cython_lapack"):
            sys.modules.pop(f"scipy.linalg.{name}", None)
    finally:
        if sys.modules.get("scipy.linalg") is shell:
            del sys.modules["scipy.linalg"]
        if not had and vars(scipy).get("linalg") is shell:
            delattr(scipy, "linalg")     # scipy's lazy __getattr__ imports the real one
    if "scipy.linalg.cython_blas" in sys.modules:
        sys.meta_path.insert(0, _ReattachCapsules())


_preload_scipy_capsules()
