# The study's protocols: sample generation, servo-controlled preparation (PA/PB/PC),
# cyclic simple shear. No file parsing here (app/case.cpp reads case files); no fits
# or figures (analysis/).
add_library(quicksand_protocols STATIC psd.cpp sample.cpp state.cpp measure.cpp runner.cpp preparation.cpp shear.cpp)
target_link_libraries(quicksand_protocols PUBLIC quicksand_measures quicksand_checkpoint fmt::fmt)
