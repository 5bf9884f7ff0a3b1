"""usdfight: crowd fight shots from singly captured motions, as USD.

Importing the package registers the ``usdFight`` schema plugin with USD (see
:mod:`usdfight.usd.schemas`), so stages opened afterwards know the Fight* types. Before
``pxr`` is loaded this only appends the plugin folder to ``PXR_PLUGINPATH_NAME`` (pxr is not
imported); once ``pxr`` is loaded it registers the folder with ``Plug.Registry``.
"""

__version__ = "0.1.0"

from usdfight.usd.schemas import register as _register_schemas

_register_schemas()
