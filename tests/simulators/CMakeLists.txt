# The plate plant's own acceptance tests (line-heating.md §5(b)7): fold angle and width loss
# of one pass, cylinder from parallel passes, bowl, saddle, mesh convergence, the §2.2 table,
# scanner statistics, turn-over.
hf_add_test(NAME simulators_plant SRCS plant_test.cpp DEPS hullform::plant)
