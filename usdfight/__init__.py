"""usdfight: crowd fight shots from singly captured motions, as USD.

Importing the package registers the ``usdFight`` schema plugin with USD (see
:mod:`usdfight.usd.schemas`), so stages opened afterwards know the Fight* types.
"""

__version__ = "0.1.0"
