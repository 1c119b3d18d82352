liquefy_add_plugin(NAME dem2d SOURCES solid/dem2d/dem2d.cpp
                   LIBS $<$<BOOL:${LIQUEFY_OPENMP}>:OpenMP::OpenMP_CXX>)
liquefy_add_plugin(NAME linear-spring-dashpot SOURCES contact/linear-spring-dashpot/linear_spring_dashpot.cpp)
liquefy_add_plugin(NAME hertz-mindlin SOURCES contact/hertz-mindlin/hertz_mindlin.cpp)
liquefy_add_plugin(NAME hpp SOURCES fluid/hpp/hpp.cpp)
liquefy_add_plugin(NAME sinusoid SOURCES driver/sinusoid/sinusoid.cpp)
liquefy_add_plugin(NAME sediment SOURCES initializer/sediment/sediment.cpp)
liquefy_add_plugin(NAME packing-file SOURCES initializer/packing-file/packing_file.cpp)
liquefy_add_plugin(NAME compaction SOURCES diagnostic/compaction/compaction.cpp)
