"""The rigid–flexible coupled model of the line robot (docs/model.md §2–§7), as pure functions in SI units."""
