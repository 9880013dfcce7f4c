"""Build the project's FMUs: variable tables to modelDescription.xml and C, compile, package.

The entry point is ``python build_fmu.py --out DIR`` (see :mod:`fmubuild.cli`); the pieces are
:mod:`fmubuild.variables` (tables), :mod:`fmubuild.codegen` (C), :mod:`fmubuild.model_description`
(XML), :mod:`fmubuild.compiler` and :mod:`fmubuild.build`.
"""
