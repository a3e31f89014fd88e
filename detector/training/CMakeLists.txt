# The training side of the method: Laplace NLL and KL losses with analytic gradients, focal and
# mixture-weight losses, and the thin SGD training path that shows their behaviour.
add_library(lasernet_training STATIC
  src/laplace_loss.cpp
  src/classification_loss.cpp
  src/noisy_regression.cpp
)
target_include_directories(lasernet_training PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
