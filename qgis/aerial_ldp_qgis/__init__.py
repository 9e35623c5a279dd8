"""aerial_ldp for QGIS: a Processing provider that runs the ``aerial-ldp`` command.

The folder is not called ``aerial_ldp`` so that it never shadows the library
in QGIS's Python; the plugin does not import the library at all.
"""


def classFactory(iface):  # noqa: N802 - the name QGIS looks for
    from .plugin import AerialLdpPlugin

    return AerialLdpPlugin(iface)
