"""Open a saved plan in QGIS (PyQGIS, system Python) and print what a user would see as JSON.

Run by ``tests/test_qgis.py`` as ``/usr/bin/python3 tests/qgis_check.py PLAN_DIR...`` with
``QT_QPA_PLATFORM=offscreen``; PyQGIS is not importable from the project's virtualenv. Per plan
folder the report holds: every GDAL warning raised while reading each file (GDAL of the system,
the one QGIS uses); per ``plan.gpkg`` layer its validity, geometry type, CRS, feature count,
whether its default style loaded from ``layer_styles``, the renderer, how many features get
no visible symbol and the categories of a categorised renderer; the renderer of ``vrf.tif``; the sublayers of ``route.gpx`` and
``route.kml`` (with the names of their features); and the pixels of each style colour in one rendered map of buildings, façades
and the tour.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from osgeo import gdal, ogr
from qgis.core import (
    Qgis,
    QgsApplication,
    QgsCategorizedSymbolRenderer,
    QgsExpressionContextUtils,
    QgsMapRendererSequentialJob,
    QgsMapSettings,
    QgsRasterLayer,
    QgsRectangle,
    QgsRenderContext,
    QgsSingleSymbolRenderer,
    QgsSymbol,
    QgsVectorLayer,
    QgsWkbTypes,
)
from qgis.PyQt.QtCore import QSize
from qgis.PyQt.QtGui import QColor, QImage

SEPARATOR = "!!::!!"  # between the fields of QgsDataProvider.subLayers() entries
MAP_SIZE = 600
TOLERANCE = 12  # per colour channel, for antialiased edges and blending


def gdal_warnings(path: Path) -> list[str]:
    """Every GDAL warning or error raised while opening ``path`` and reading all of it."""
    messages: list[str] = []

    def collect(err_class: int, _err_no: int, message: str) -> None:
        if err_class >= gdal.CE_Warning:
            messages.append(message)

    gdal.PushErrorHandler(collect)
    try:
        if path.suffix == ".tif":
            raster = gdal.Open(str(path))
            raster.GetRasterBand(1).ReadAsArray()
        else:
            vector = ogr.Open(str(path))
            for i in range(vector.GetLayerCount()):
                for _ in vector.GetLayer(i):
                    pass
    finally:
        gdal.PopErrorHandler()
    return messages


def visible(symbol: QgsSymbol) -> bool:
    """Whether the symbol paints anything: opaque enough and a coloured, enabled layer."""
    return symbol.opacity() > 0 and any(
        layer.enabled() and (layer.color().alpha() > 0 or layer.strokeColor().alpha() > 0)
        for layer in symbol.symbolLayers()
    )


def without_symbol(layer: QgsVectorLayer) -> int:
    """Features that the layer's renderer draws with no visible symbol (or not at all)."""
    if layer.renderer() is None:  # a table without geometry
        return layer.featureCount()
    context = QgsRenderContext()
    context.expressionContext().appendScope(QgsExpressionContextUtils.layerScope(layer))
    renderer = layer.renderer().clone()
    renderer.startRender(context, layer.fields())
    missing = 0
    for feature in layer.getFeatures():
        context.expressionContext().setFeature(feature)
        symbols = renderer.symbolsForFeature(feature, context)
        missing += not any(visible(s) for s in symbols)
    renderer.stopRender(context)
    return missing


def vector_report(layer: QgsVectorLayer, message: str, loaded: bool) -> dict[str, Any]:
    """What QGIS made of one GeoPackage layer (``message, loaded``: of its default style)."""
    return {
        "valid": layer.isValid(),
        "geometry_type": QgsWkbTypes.displayString(layer.wkbType()),
        "crs": layer.crs().authid(),
        "features": layer.featureCount(),
        "style_loaded": loaded,
        "style_message": message,
        "styles_in_database": layer.listStylesInDatabase()[0],
        "renderer": None if layer.renderer() is None else layer.renderer().type(),
        "without_symbol": without_symbol(layer),
        "categories": categories(layer),
    }


def categories(layer: QgsVectorLayer) -> list[dict[str, Any]]:
    """Per category of a categorised renderer: value, label, colour, visibility, features."""
    renderer = layer.renderer()
    if not isinstance(renderer, QgsCategorizedSymbolRenderer):
        return []
    index = layer.fields().indexOf(renderer.classAttribute())
    values = [str(f.attributes()[index]).lower() for f in layer.getFeatures()]
    return [
        {
            "value": str(category.value()),
            "label": category.label(),
            "colour": category.symbol().color().name(),
            "visible": visible(category.symbol()),
            "features": values.count(str(category.value()).lower()),
        }
        for category in renderer.categories()
    ]


def sublayers(path: Path) -> dict[str, dict[str, Any]]:
    """Each sublayer QGIS offers for a file, opened with the ogr provider."""
    probe = QgsVectorLayer(str(path), "probe", "ogr")
    found = {}
    for entry in probe.dataProvider().subLayers():
        _, name, _, geometry_type, *_ = entry.split(SEPARATOR)
        layer = QgsVectorLayer(f"{path}|layername={name}|geometrytype={geometry_type}", name, "ogr")
        found[f"{name}:{geometry_type}"] = {
            "valid": layer.isValid(),
            "crs": layer.crs().authid(),
            "features": layer.featureCount(),
            "names": sorted(
                str(f["name"]) for f in layer.getFeatures() if layer.fields().indexOf("name") >= 0
            ),
        }
    return found


def colour_classes(layer: QgsVectorLayer) -> dict[str, tuple[QColor, int]]:
    """Per category (or the single symbol): its colour and how many features fall into it."""
    renderer = layer.renderer()
    if isinstance(renderer, QgsSingleSymbolRenderer):
        return {layer.name(): (renderer.symbol().color(), layer.featureCount())}
    assert isinstance(renderer, QgsCategorizedSymbolRenderer), renderer.type()
    index = layer.fields().indexOf(renderer.classAttribute())
    values = [str(f.attributes()[index]).lower() for f in layer.getFeatures()]
    return {
        f"{layer.name()} {category.value()}": (
            category.symbol().color(),
            values.count(str(category.value()).lower()),
        )
        for category in renderer.categories()
    }


def render_report(layers: list[QgsVectorLayer]) -> dict[str, dict[str, Any]]:
    """Render the layers (first on top) and count the pixels near each style colour."""
    extent = QgsRectangle(layers[0].extent())
    for layer in layers[1:]:
        extent.combineExtentWith(layer.extent())
    extent.scale(1.05)
    settings = QgsMapSettings()
    settings.setLayers(layers)
    settings.setDestinationCrs(layers[0].crs())
    settings.setExtent(extent)
    settings.setOutputSize(QSize(MAP_SIZE, MAP_SIZE))
    settings.setBackgroundColor(QColor(255, 255, 255))
    job = QgsMapRendererSequentialJob(settings)
    job.start()
    job.waitForFinished()
    image = job.renderedImage().convertToFormat(QImage.Format_RGB32)
    pixels = np.frombuffer(image.constBits().asstring(image.sizeInBytes()), dtype=np.uint8)
    bgr = pixels.reshape(image.height(), image.bytesPerLine() // 4, 4)[:, : image.width(), :3]
    rgb = bgr[..., ::-1].astype(int)
    report = {}
    for layer in layers:
        for label, (colour, features) in colour_classes(layer).items():
            target = np.array([colour.red(), colour.green(), colour.blue()])
            near = np.abs(rgb - target).max(axis=-1) <= TOLERANCE
            report[label] = {
                "colour": target.tolist(),
                "features": features,
                "pixels": int(near.sum()),
            }
    return report


def check(folder: Path) -> dict[str, Any]:
    """The report of one plan folder."""
    gpkg = folder / "plan.gpkg"
    probe = QgsVectorLayer(str(gpkg), "probe", "ogr")
    names = [entry.split(SEPARATOR)[1] for entry in probe.dataProvider().subLayers()]
    layers = {name: QgsVectorLayer(f"{gpkg}|layername={name}", name, "ogr") for name in names}
    styles = {name: layer.loadDefaultStyle() for name, layer in layers.items()}
    vrf = QgsRasterLayer(str(folder / "vrf.tif"), "vrf")
    return {
        "gdal_warnings": {
            name: gdal_warnings(folder / name)
            for name in ("plan.gpkg", "vrf.tif", "route.gpx", "route.kml")
        },
        "layers": {name: vector_report(layer, *styles[name]) for name, layer in layers.items()},
        "vrf": {
            "valid": vrf.isValid(),
            "crs": vrf.crs().authid(),
            "renderer": vrf.renderer().type(),
        },
        "route.gpx": sublayers(folder / "route.gpx"),
        "route.kml": sublayers(folder / "route.kml"),
        "render": render_report([layers["route"], layers["facades"], layers["buildings"]]),
    }


def main(folders: list[str]) -> None:
    """Print the JSON report of every plan folder, keyed by the folder as given."""
    app = QgsApplication([], False)
    app.initQgis()
    try:
        report = {
            "qgis": Qgis.QGIS_VERSION,
            "gdal": gdal.__version__,
            "plans": {folder: check(Path(folder)) for folder in folders},
        }
    finally:
        app.exitQgis()
    json.dump(report, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1:])
