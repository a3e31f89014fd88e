# Command-line tools, each with its code in a folder of its own.
add_subdirectory(convert)
add_subdirectory(infer)
add_subdirectory(detect)
add_subdirectory(sim)
add_subdirectory(label_uncertainty)
add_subdirectory(eval)
add_subdirectory(train_regression)
add_subdirectory(project)
