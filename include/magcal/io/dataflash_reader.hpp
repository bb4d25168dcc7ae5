// magcal/io/dataflash_reader.hpp - ArduPilot DataFlash logs (.BIN): the compass (MAG), the
// accelerometer and gyroscope (IMU, or ACC and GYR), the autopilot's attitude (ATT) and the
// parameters (PARM), read message by message as the log's own FMT messages define them.
//
// Desktop tier: allocates, throws InputError. The file is read in chunks (a message is at most
// 255 bytes), so memory grows with the samples kept, not with the file.
//
// MAG.MagX/Y/Z is the field after ArduPilot's stored calibration, in ArduPilot's body frame
// (after COMPASS_ORIENT, or AHRS_ORIENTATION for an internal compass), in milligauss:
//
//     c = M (s (r + o)) + mo        M = [[DIA_X, ODI_X, ODI_Y],
//                                        [ODI_X, DIA_Y, ODI_Z],
//                                        [ODI_Y, ODI_Z, DIA_Z]]
//
// r the body-frame field before correction, o = COMPASS_OFS*, s = COMPASS_SCALE* (only when it
// lies in [1/1.5, 1.5]; 1 otherwise), mo the motor compensation that was added (logged in
// MAG.MOX/MOY/MOZ). By default the reader undoes it, r = M^-1 (c - mo) / s - o, with the PARM
// values in effect when each sample was logged, so that the fit is of the uncorrected field in
// the frame where COMPASS_* apply (docs/formats.md, "ArduPilot DataFlash").
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "magcal/io/log_samples.hpp"

namespace magcal::io {

/// How to read a DataFlash log.
struct DataflashOptions {
  /// The MAG instance to read (the MAG.I field; MAG2 and MAG3 of older logs are instances 1 and
  /// 2); -1 reads instance 0 when the log has it, else the lowest present.
  int instance = -1;
  /// True keeps MAG.MagX/Y/Z as logged, with ArduPilot's stored calibration applied
  /// (LogSamples::mag_already_corrected); false (the default) undoes it.
  bool autopilot_corrected = false;
  /// The read buffer in bytes (at least 512; the default 1 MiB). Smaller only in tests.
  std::size_t buffer_size = std::size_t{1} << 20;
};

/// ArduPilot's compass correction of one instance, as its parameters define it (all in mG).
struct ArdupilotCompassCorrection {
  Eigen::Vector3d offsets = Eigen::Vector3d::Zero();       ///< COMPASS_OFS*_X/Y/Z, added
  Eigen::Vector3d diagonals = Eigen::Vector3d::Ones();     ///< COMPASS_DIA*_X/Y/Z (0,0,0 -> 1,1,1)
  Eigen::Vector3d offdiagonals = Eigen::Vector3d::Zero();  ///< COMPASS_ODI*_X/Y/Z
  double scale = 1.0;  ///< COMPASS_SCALE*, as applied: 1 when outside [1/1.5, 1.5] (0 = unset)
  /// The symmetric matrix M of DIA and ODI.
  Eigen::Matrix3d matrix() const;
  /// The field before correction from a logged one: M^-1 (corrected - motor) / scale - offsets.
  Eigen::Vector3d undo(const Eigen::Vector3d& corrected_mg,
                       const Eigen::Vector3d& motor_offset_mg) const;
};

/// A message type as the log's FMT message defines it.
struct DataflashFormat {
  int type = 0;                      ///< the message id (the third header byte)
  int length = 0;                    ///< bytes, the 3-byte header included
  std::string name;                  ///< e.g. "MAG"
  std::string format;                ///< one type character per field, e.g. "QBhhhhhhhhhBI"
  std::vector<std::string> columns;  ///< one name per field
};

/// What a DataFlash log holds, with the samples.
struct DataflashLog {
  /// mag (mG, "ardupilot-body"), accel (m/s^2), gyro (rad/s), attitude (ATT Roll, Pitch, Yaw in
  /// degrees), warnings; format kDataflash.
  LogSamples samples;
  /// PARM: the last value of each parameter in the log.
  std::map<std::string, double> parameters;
  /// Messages read, by name (FMT included).
  std::map<std::string, std::size_t> message_counts;
  /// The MAG instances present, with their number of messages.
  std::map<int, std::size_t> mag_instances;
  /// The MAG instance read.
  int instance = 0;
  /// The correction undone (the values in effect at the first sample read); nullopt when it was
  /// kept (DataflashOptions::autopilot_corrected).
  std::optional<ArdupilotCompassCorrection> correction;
  /// The formats the log defines, by type.
  std::map<int, DataflashFormat> formats;
  std::uint64_t bytes_read = 0;     ///< the file's size as read
  std::uint64_t bytes_skipped = 0;  ///< bytes between messages that were not a message
  bool truncated = false;           ///< the log ends inside a message
};

/// Reads the DataFlash log at `path` ("-" reads standard input, named "<stdin>"). Throws
/// InputError: kCannotOpen, kReadFailed; kBadLog when the file does not start with a DataFlash
/// message, an FMT message is malformed, or the compass parameters cannot be undone; kNoData when
/// it holds no MAG message; kAmbiguousSeries when the requested instance is absent. Each says
/// "FILE: byte OFFSET: found ..., expected ..." where an offset applies. A log that ends inside a
/// message is read up to its last whole message, with a warning; bytes between messages that are
/// not one are skipped up to the next 0xA3 0x95 header, and a warning says how many.
DataflashLog read_dataflash(const std::string& path, const DataflashOptions& options = {});

}  // namespace magcal::io
