"""Code generation: the tracking laws as self-contained C99 for a drive (issue 27, item 4).

Pure functions returning C source text (no file I/O, no compiler calls): the CLI
(``flexjoint export-c``) writes the files, compiles and times them.
"""

from flexjoint.codegen.c_law import CLaw, export_c, timing_harness_c

__all__ = ["CLaw", "export_c", "timing_harness_c"]
