"""Mission planner: from an orbital image and its pixel scale to a landing zone, a rover
route and a goal on the pit rim. Sees only the image; imports neither ``sim`` nor rerun."""
