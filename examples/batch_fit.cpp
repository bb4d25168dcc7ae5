// Desktop use of the library: read a sample file, run the calibration pipeline, print the
// calibration as the JSON that `magcal fit --json` writes.
//
//     example_batch_fit data/qmc5883l-tumble/filtered_raw_data.csv
//
// Exit codes: 0 a calibration (any verdict), 3 unreadable input, 4 refused (the reason on
// standard error).
#include <cstdio>
#include <exception>
#include <vector>

#include "magcal/io.hpp"
#include "magcal/pipeline.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s FILE\n", argv[0]);
    return 2;
  }
  std::vector<Eigen::Vector3d> samples;
  magcal::io::ReaderInfo info;
  try {
    magcal::io::SampleReader reader(argv[1], {});
    reader.read_all(&samples);
    info = reader.info();
  } catch (const magcal::io::InputError& e) {
    std::fprintf(stderr, "%s\n", e.what());  // FILE:LINE:COL: what was wrong, what to do
    return 3;
  }

  magcal::pipeline::CalibrateOptions options;  // ml, model chosen by BIC, robust loss auto
  const magcal::pipeline::Outcome outcome = magcal::pipeline::calibrate(samples, options);
  if (!outcome.accepted()) {
    std::fprintf(stderr, "refused (%s): %s\n", magcal::pipeline::to_string(outcome.refusal.kind),
                 outcome.refusal.message.c_str());
    return 4;
  }
  const magcal::io::CalibrationRecord record =
      magcal::pipeline::make_record(outcome, {argv[1], info.mag_column_names});
  std::printf("%s\n", magcal::io::to_json_string(record).c_str());
  std::fprintf(stderr, "verdict %s\n", magcal::pipeline::to_string(outcome.verdict.rating));
  return 0;
}
