"""The build: variable tables to modelDescription.xml, C and docs; compile; package the FMUs.

The pieces are :mod:`sprayboom.fmubuild.variables` (tables, model discovery), :mod:`sprayboom.fmubuild.codegen` (C),
:mod:`sprayboom.fmubuild.model_description` (XML and docs), :mod:`sprayboom.fmubuild.log_categories`,
:mod:`sprayboom.fmubuild.design_file` (the controller design file), :mod:`sprayboom.fmubuild.units` (units and display
units), :mod:`sprayboom.fmubuild.legal` (the licence the FMUs state), :mod:`sprayboom.fmubuild.compiler` and
:mod:`sprayboom.fmubuild.build`; ``python build_fmu.py`` is the command line (:mod:`sprayboom.build_command`).
"""
