"""Generic code-generation layer: compile CasADi functions, cache them, evaluate them on numpy.

* :func:`compile_functions` generates one C file for a set of functions, compiles it into a
  cached shared library and returns a :class:`FunctionLibrary` of ``casadi.external``
  functions, or, with a :class:`CodegenWarning`, the symbolic functions when no compiler is
  available (or ``PAR4_NO_COMPILE=1``).
* :func:`symbolic_library` wraps the uncompiled functions behind the same interface.
* :class:`BatchEvaluator` calls any :class:`casadi.Function` with numpy arrays, one sample
  ``(r,)`` or a batch ``(N, r)``, time first; ``lib.evaluator(name)`` gives a cached one.
* :func:`export_c_library` writes a standalone C library (source, header, build script,
  README).
* :func:`build_program` compiles a one-file C++ program once into the same cache (content
  key, lock, atomic install, progress on stderr); :class:`ToolchainUnavailableError` says
  that nothing can be compiled here.

This package depends only on casadi, numpy, the standard library and the leaf modules
:mod:`par4_pino.errors` and ``par4_pino._io`` (temporary files).
"""

from par4_pino.codegen.build import (
    BLOCK_MAX_IO,
    BLOCK_SIZE,
    DEFAULT_FLAGS,
    cached_library,
    compile_functions,
    default_cache_dir,
)
from par4_pino.codegen.errors import (
    CodegenError,
    CodegenWarning,
    ExportError,
    LibraryNameError,
    ToolchainUnavailableError,
)
from par4_pino.codegen.evaluator import BatchEvaluator
from par4_pino.codegen.export import check_library_name, export_c_library
from par4_pino.codegen.library import FunctionLibrary, symbolic_library
from par4_pino.codegen.program import Program, build_program

__all__ = [
    "BLOCK_MAX_IO",
    "BLOCK_SIZE",
    "DEFAULT_FLAGS",
    "BatchEvaluator",
    "CodegenError",
    "CodegenWarning",
    "ExportError",
    "FunctionLibrary",
    "LibraryNameError",
    "Program",
    "ToolchainUnavailableError",
    "build_program",
    "cached_library",
    "check_library_name",
    "compile_functions",
    "default_cache_dir",
    "export_c_library",
    "symbolic_library",
]
