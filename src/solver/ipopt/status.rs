//! Ipopt's `ApplicationReturnStatus` as a Rust enum.

use std::fmt;

/// How an Ipopt run ended: one variant per `ApplicationReturnStatus` code of
/// Ipopt 3.11 (plus `Maximum_WallTime_Exceeded` of 3.12+ and a catch-all for
/// codes of future versions).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum SolveStatus {
    /// `Solve_Succeeded` (0): converged to the desired tolerance `tol`.
    SolveSucceeded,
    /// `Solved_To_Acceptable_Level` (1): converged only to `acceptable_tol`.
    SolvedToAcceptableLevel,
    /// `Infeasible_Problem_Detected` (2): converged to a point of (local)
    /// infeasibility.
    InfeasibleProblemDetected,
    /// `Search_Direction_Becomes_Too_Small` (3).
    SearchDirectionBecomesTooSmall,
    /// `Diverging_Iterates` (4).
    DivergingIterates,
    /// `User_Requested_Stop` (5): the intermediate callback returned false.
    UserRequestedStop,
    /// `Feasible_Point_Found` (6): only in square-problem mode.
    FeasiblePointFound,
    /// `Maximum_Iterations_Exceeded` (-1).
    MaximumIterationsExceeded,
    /// `Restoration_Failed` (-2).
    RestorationFailed,
    /// `Error_In_Step_Computation` (-3).
    ErrorInStepComputation,
    /// `Maximum_CpuTime_Exceeded` (-4).
    MaximumCpuTimeExceeded,
    /// `Maximum_WallTime_Exceeded` (-5): the wall-time budget
    /// [`IpoptOptions::max_wall_time`](super::IpoptOptions::max_wall_time)
    /// (checked by this adapter, whatever the Ipopt version) or Ipopt's own
    /// `max_wall_time` (3.12 and later) ran out.
    MaximumWallTimeExceeded,
    /// `Not_Enough_Degrees_Of_Freedom` (-10).
    NotEnoughDegreesOfFreedom,
    /// `Invalid_Problem_Definition` (-11).
    InvalidProblemDefinition,
    /// `Invalid_Option` (-12).
    InvalidOption,
    /// `Invalid_Number_Detected` (-13): NaN or Inf in a function value.
    InvalidNumberDetected,
    /// `Unrecoverable_Exception` (-100).
    UnrecoverableException,
    /// `NonIpopt_Exception_Thrown` (-101).
    NonIpoptExceptionThrown,
    /// `Insufficient_Memory` (-102).
    InsufficientMemory,
    /// `Internal_Error` (-199).
    InternalError,
    /// A code this adapter does not know (a newer Ipopt).
    Unknown(i32),
}

impl SolveStatus {
    /// Maps Ipopt's integer return code.
    pub fn from_code(code: i32) -> Self {
        use SolveStatus::*;
        match code {
            0 => SolveSucceeded,
            1 => SolvedToAcceptableLevel,
            2 => InfeasibleProblemDetected,
            3 => SearchDirectionBecomesTooSmall,
            4 => DivergingIterates,
            5 => UserRequestedStop,
            6 => FeasiblePointFound,
            -1 => MaximumIterationsExceeded,
            -2 => RestorationFailed,
            -3 => ErrorInStepComputation,
            -4 => MaximumCpuTimeExceeded,
            -5 => MaximumWallTimeExceeded,
            -10 => NotEnoughDegreesOfFreedom,
            -11 => InvalidProblemDefinition,
            -12 => InvalidOption,
            -13 => InvalidNumberDetected,
            -100 => UnrecoverableException,
            -101 => NonIpoptExceptionThrown,
            -102 => InsufficientMemory,
            -199 => InternalError,
            other => Unknown(other),
        }
    }

    /// Ipopt's integer return code.
    pub fn code(self) -> i32 {
        use SolveStatus::*;
        match self {
            SolveSucceeded => 0,
            SolvedToAcceptableLevel => 1,
            InfeasibleProblemDetected => 2,
            SearchDirectionBecomesTooSmall => 3,
            DivergingIterates => 4,
            UserRequestedStop => 5,
            FeasiblePointFound => 6,
            MaximumIterationsExceeded => -1,
            RestorationFailed => -2,
            ErrorInStepComputation => -3,
            MaximumCpuTimeExceeded => -4,
            MaximumWallTimeExceeded => -5,
            NotEnoughDegreesOfFreedom => -10,
            InvalidProblemDefinition => -11,
            InvalidOption => -12,
            InvalidNumberDetected => -13,
            UnrecoverableException => -100,
            NonIpoptExceptionThrown => -101,
            InsufficientMemory => -102,
            InternalError => -199,
            Unknown(code) => code,
        }
    }

    /// The exact spelling of Ipopt's enum constant, e.g. `Solve_Succeeded`.
    pub fn ipopt_name(self) -> &'static str {
        use SolveStatus::*;
        match self {
            SolveSucceeded => "Solve_Succeeded",
            SolvedToAcceptableLevel => "Solved_To_Acceptable_Level",
            InfeasibleProblemDetected => "Infeasible_Problem_Detected",
            SearchDirectionBecomesTooSmall => "Search_Direction_Becomes_Too_Small",
            DivergingIterates => "Diverging_Iterates",
            UserRequestedStop => "User_Requested_Stop",
            FeasiblePointFound => "Feasible_Point_Found",
            MaximumIterationsExceeded => "Maximum_Iterations_Exceeded",
            RestorationFailed => "Restoration_Failed",
            ErrorInStepComputation => "Error_In_Step_Computation",
            MaximumCpuTimeExceeded => "Maximum_CpuTime_Exceeded",
            MaximumWallTimeExceeded => "Maximum_WallTime_Exceeded",
            NotEnoughDegreesOfFreedom => "Not_Enough_Degrees_Of_Freedom",
            InvalidProblemDefinition => "Invalid_Problem_Definition",
            InvalidOption => "Invalid_Option",
            InvalidNumberDetected => "Invalid_Number_Detected",
            UnrecoverableException => "Unrecoverable_Exception",
            NonIpoptExceptionThrown => "NonIpopt_Exception_Thrown",
            InsufficientMemory => "Insufficient_Memory",
            InternalError => "Internal_Error",
            Unknown(_) => "Unknown_Return_Status",
        }
    }

    /// `Solve_Succeeded` or `Solved_To_Acceptable_Level`.
    pub fn is_success(self) -> bool {
        matches!(
            self,
            SolveStatus::SolveSucceeded | SolveStatus::SolvedToAcceptableLevel
        )
    }
}

/// Serialised as Ipopt's name of the status ([`SolveStatus::ipopt_name`],
/// e.g. `"Solve_Succeeded"`), the form Ipopt's own output uses.
impl serde::Serialize for SolveStatus {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.ipopt_name())
    }
}

impl fmt::Display for SolveStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SolveStatus::Unknown(code) => write!(f, "unknown Ipopt return status {code}"),
            s => f.write_str(s.ipopt_name()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::ffi;
    use super::SolveStatus;

    /// The codes and names must match the installed header, constant by
    /// constant (bindgen names them `ApplicationReturnStatus_<Ipopt name>`).
    #[test]
    fn codes_and_names_match_the_installed_header() {
        macro_rules! check {
            ($($name:ident),* $(,)?) => {$(
                let code = paste_const!($name);
                let status = SolveStatus::from_code(code);
                assert_eq!(status.ipopt_name(), stringify!($name));
                assert_eq!(status.code(), code);
            )*};
        }
        macro_rules! paste_const {
            (Solve_Succeeded) => {
                ffi::ApplicationReturnStatus_Solve_Succeeded
            };
            (Solved_To_Acceptable_Level) => {
                ffi::ApplicationReturnStatus_Solved_To_Acceptable_Level
            };
            (Infeasible_Problem_Detected) => {
                ffi::ApplicationReturnStatus_Infeasible_Problem_Detected
            };
            (Search_Direction_Becomes_Too_Small) => {
                ffi::ApplicationReturnStatus_Search_Direction_Becomes_Too_Small
            };
            (Diverging_Iterates) => {
                ffi::ApplicationReturnStatus_Diverging_Iterates
            };
            (User_Requested_Stop) => {
                ffi::ApplicationReturnStatus_User_Requested_Stop
            };
            (Feasible_Point_Found) => {
                ffi::ApplicationReturnStatus_Feasible_Point_Found
            };
            (Maximum_Iterations_Exceeded) => {
                ffi::ApplicationReturnStatus_Maximum_Iterations_Exceeded
            };
            (Restoration_Failed) => {
                ffi::ApplicationReturnStatus_Restoration_Failed
            };
            (Error_In_Step_Computation) => {
                ffi::ApplicationReturnStatus_Error_In_Step_Computation
            };
            (Maximum_CpuTime_Exceeded) => {
                ffi::ApplicationReturnStatus_Maximum_CpuTime_Exceeded
            };
            (Not_Enough_Degrees_Of_Freedom) => {
                ffi::ApplicationReturnStatus_Not_Enough_Degrees_Of_Freedom
            };
            (Invalid_Problem_Definition) => {
                ffi::ApplicationReturnStatus_Invalid_Problem_Definition
            };
            (Invalid_Option) => {
                ffi::ApplicationReturnStatus_Invalid_Option
            };
            (Invalid_Number_Detected) => {
                ffi::ApplicationReturnStatus_Invalid_Number_Detected
            };
            (Unrecoverable_Exception) => {
                ffi::ApplicationReturnStatus_Unrecoverable_Exception
            };
            (NonIpopt_Exception_Thrown) => {
                ffi::ApplicationReturnStatus_NonIpopt_Exception_Thrown
            };
            (Insufficient_Memory) => {
                ffi::ApplicationReturnStatus_Insufficient_Memory
            };
            (Internal_Error) => {
                ffi::ApplicationReturnStatus_Internal_Error
            };
        }
        check!(
            Solve_Succeeded,
            Solved_To_Acceptable_Level,
            Infeasible_Problem_Detected,
            Search_Direction_Becomes_Too_Small,
            Diverging_Iterates,
            User_Requested_Stop,
            Feasible_Point_Found,
            Maximum_Iterations_Exceeded,
            Restoration_Failed,
            Error_In_Step_Computation,
            Maximum_CpuTime_Exceeded,
            Not_Enough_Degrees_Of_Freedom,
            Invalid_Problem_Definition,
            Invalid_Option,
            Invalid_Number_Detected,
            Unrecoverable_Exception,
            NonIpopt_Exception_Thrown,
            Insufficient_Memory,
            Internal_Error,
        );
    }

    #[test]
    fn success_and_unknown_codes() {
        assert!(SolveStatus::SolveSucceeded.is_success());
        assert!(SolveStatus::SolvedToAcceptableLevel.is_success());
        assert!(!SolveStatus::InfeasibleProblemDetected.is_success());
        assert!(!SolveStatus::UserRequestedStop.is_success());
        assert_eq!(SolveStatus::from_code(42), SolveStatus::Unknown(42));
        assert_eq!(SolveStatus::Unknown(42).code(), 42);
    }
}
