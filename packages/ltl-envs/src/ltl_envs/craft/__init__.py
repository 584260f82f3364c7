"""The Craft domain: world dynamics, closer-until, exact planner, map pools, env, rendering."""
