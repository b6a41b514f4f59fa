# Analysis of finished results: strength-curve fits (Eigen), campaign summaries, and the
# figure script's launcher (figures.py is installed beside the binary).
add_library(quicksand_analysis STATIC fits.cpp campaign.cpp)
target_compile_definitions(quicksand_analysis PRIVATE QS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(quicksand_analysis PUBLIC quicksand_measures quicksand_checkpoint PRIVATE Eigen3::Eigen fmt::fmt)
install(FILES figures.py DESTINATION share/quicksand)
