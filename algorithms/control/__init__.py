"""Controllers that close the loop through the testbed's perception (our addition)."""
