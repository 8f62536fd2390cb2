"""GIS-ready products of a plan, in the input image's CRS (site metres when it has none):
the hazard mask and the rover and lander C-spaces as GeoTIFFs with the image's transform; one
GeoPackage with layers ``hazards`` (polygons), ``lz_candidates`` (points), ``route`` (line),
``goal`` (goal, LZ and rim goal points) and ``track`` (the driven line); ``route.geojson`` in
longitude/latitude where the CRS names the body; and ``map_coordinates``, plan.json's ``map``
section (the LZ and goal in map coordinates and longitude/latitude).

Modules: ``write`` (the files), ``geo`` (map and body coordinates), ``geometry`` (polygons of
masks, WKB).
"""

from planner.products.geo import map_coordinates, to_lonlat
from planner.products.write import GEOTIFFS, GPKG_FILE, LAYERS, ROUTE_GEOJSON, write_products

__all__ = ["GEOTIFFS", "GPKG_FILE", "LAYERS", "ROUTE_GEOJSON", "map_coordinates", "to_lonlat",
           "write_products"]
