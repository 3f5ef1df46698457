# Broken plugins for the loader's error tests (tests/test_plugins.cpp).
set(kinds duplicate_builtin duplicate_lod throws abi_mismatch layout_mismatch no_entry missing_symbol two_ids)
set(i 1)
foreach(k IN LISTS kinds)
  spindrift_add_plugin(bad_${k} bad_plugins.cpp)
  target_compile_definitions(bad_${k} PRIVATE BAD_PLUGIN_KIND=${i})
  math(EXPR i "${i} + 1")
endforeach()
