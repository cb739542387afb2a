add_subdirectory(hullform)
if(TARGET hullform_forming AND TARGET hullform_plant)
  add_subdirectory(hullform-sim)
endif()
