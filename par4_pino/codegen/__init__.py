"""Generic code-generation layer: compile CasADi functions, cache them, evaluate them on numpy.

:func:`compile_functions` → :class:`FunctionLibrary` (a cached shared library, or the
symbolic functions with a :class:`CodegenWarning` where nothing compiles);
:func:`symbolic_library`; :class:`BatchEvaluator` (numpy in, time first);
:func:`export_c_library`; :func:`build_program` (a cached C++ program);
:class:`ToolchainUnavailableError`. It depends only on casadi, numpy, the standard library,
:mod:`par4_pino.errors` and ``par4_pino._io``. Details: docs/contributing.md, §The layers
(Module notes: ``par4_pino.codegen``).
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
