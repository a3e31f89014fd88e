/* Runs one KITTI .bin sweep through a LaserNet weight file with the C API and prints the detections.
 *   embed_detect model.lnw sweep.bin [threads] */
#include <lasernet/lasernet.h>
#include <stdio.h>
#include <stdlib.h>

#if LASERNET_VERSION_MAJOR != 0
#error "this example is written for lasernet-cpu 0.x"
#endif

int main(int argc, char** argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: %s model.lnw sweep.bin [threads]\n", argv[0]);
    return 2;
  }
  FILE* f = fopen(argv[2], "rb");
  if (f == NULL) {
    fprintf(stderr, "cannot open %s\n", argv[2]);
    return 1;
  }
  fseek(f, 0, SEEK_END);
  const long bytes = ftell(f);
  fseek(f, 0, SEEK_SET);
  float* records = malloc(bytes > 0 ? (size_t)bytes : 1);
  const size_t count = fread(records, 16, (size_t)bytes / 16, f);
  fclose(f);

  lasernet_options options;
  lasernet_default_options(&options);
  options.threads = argc > 3 ? atoi(argv[3]) : 1;
  lasernet_detector* detector = NULL;
  if (lasernet_detector_create(argv[1], &options, &detector) != LASERNET_OK) {
    fprintf(stderr, "create failed: %s\n", lasernet_last_create_error());
    free(records);
    return 1;
  }
  /* KITTI records are x, y, z, reflectance: 16-byte stride, fields at 0, 4, 8, 12. */
  const lasernet_point_cloud cloud = {records, count, 16, 0, 4, 8, 12};
  const lasernet_status status = lasernet_detect(detector, &cloud);
  if (status != LASERNET_OK) {
    fprintf(stderr, "detect failed (%d): %s\n", (int)status, lasernet_last_error(detector));
  } else {
    size_t n = 0;
    const lasernet_detection* dets = lasernet_detections(detector, &n);
    lasernet_stage_times times;
    lasernet_stage_times_of(detector, &times);
    printf("lasernet %s (headers %s): %zu points, %zu detections, network %.1f ms\n", lasernet_version_string(),
           LASERNET_VERSION_STRING, count, n, times.network_ms);
    for (size_t i = 0; i < n && i < 10; ++i)
      printf("  %-10s score %.3f centre (%.2f, %.2f) heading %.2f size %.2f x %.2f sigma %.3f\n",
             lasernet_class_name(detector, dets[i].class_index), dets[i].score, dets[i].center_x, dets[i].center_y,
             dets[i].heading, dets[i].length, dets[i].width, dets[i].corner_scales[0]);
  }
  lasernet_detector_destroy(detector);
  free(records);
  return status == LASERNET_OK ? 0 : 1;
}
