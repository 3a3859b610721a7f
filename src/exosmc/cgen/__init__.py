"""C from the package's own kernels: :mod:`~exosmc.cgen.translate` turns scalar Python kernels into
C99 that computes the same bits."""

from exosmc.cgen.translate import TranslationError, Unit

__all__ = ["TranslationError", "Unit"]
