"""The rigid–flexible coupled model of the line robot (MODEL.md §2–§7), as pure functions in SI units."""
