"""The simulator side: it holds the truth of a scene (terrain, every rock) and drives a
MuJoCo rover along a plan. It may import ``planner``; ``planner`` never imports it."""
