"""`FmuSlaveBase`: what an FMI 2.0 and an FMI 3.0 co-simulation slave share.

The way FMPy's ``_FMU`` serves ``FMU2Slave`` and ``FMU3Slave``: the base owns
the file checks (the FMU exists, its fmiVersion, a binary for this platform
under the version's folder: ``binaries/<platform>`` for FMI 2.0,
``binaries/<platform tuple>`` for FMI 3.0), the extraction (once per process
and file content), the error path (`_call` / `_fail`: the call, its status by
the version's name, what the FMU logged), the FMU's log (the last messages,
kept per instance), terminate and free (each once; nothing after a Fatal) and
reset with the parameters re-applied. A subclass (orchestrator/fmi2_slave.py,
orchestrator/fmi3/slave.py) names the FMI calls of its version and moves the
values through the project's own ctypes binding of that version.

Instance reuse (`keep_instance`): a slave whose instance is kept is not freed
by `free()`; its next `instantiate()` resets it instead (fmi2Reset /
fmi3Reset, then the parameters), which gives a run bit-identical to one of a
fresh instance (tests/orchestrator/test_slave_reset.py). `release()` frees it.
"""
from __future__ import annotations

import collections
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Any, Callable, ClassVar, Mapping

from .slave import Slave, SlaveError, sha256

#: FMI status value of Fatal in both versions (after it nothing may be called)
FATAL = 4


class _Extracted:
    """FMUs unzipped once per process (per file content), removed at exit."""

    _dirs: dict[str, Path] = {}
    _root: Path | None = None

    @classmethod
    def get(cls, fmu: Path, private: bool = False) -> Path:
        from fmpy import extract

        key = sha256(fmu)
        if not private and key in cls._dirs:
            return cls._dirs[key]
        if cls._root is None:
            import atexit

            cls._root = Path(tempfile.mkdtemp(prefix="cfmmr-fmus-"))
            atexit.register(shutil.rmtree, cls._root, True)
        d = Path(tempfile.mkdtemp(dir=cls._root, prefix=fmu.stem + "-"))
        extract(str(fmu), str(d))
        if not private:
            cls._dirs[key] = d
        return d


class FmuSlaveBase(Slave):
    """One co-simulation FMU instance; a subclass per FMI version fills in the calls.

    Subclasses set `FMI_VERSION` ("2" or "3"), `STATUS_NAMES` (status value -> name),
    `CALL_PREFIX` ("fmi2" / "fmi3"), and implement `_binary_folder`,
    `_describe_variables`, `_check_parameter`, `_new_instance` and the value calls.
    """

    FMI_VERSION: ClassVar[str] = ""
    STATUS_NAMES: ClassVar[Mapping[int, str]] = {}
    CALL_PREFIX: ClassVar[str] = ""
    #: how many of the FMU's last log messages an error message quotes
    LOG_LINES: ClassVar[int] = 8

    def __init__(self, name: str, fmu: Path | str, parameters: Mapping[str, Any] | None = None,
                 model_description: Any = None):
        self.name = name
        self.fmu = Path(fmu)
        if not self.fmu.exists():
            raise FileNotFoundError(f"instance {name}: FMU file {self.fmu} does not exist")
        md = model_description or self._read_model_description()
        self._check_version(md)
        self.model_description = md
        self._check_binary()
        self._describe_variables(md)
        self.parameters: dict[str, Any] = {}
        self.set_parameters(parameters or {})
        self._fmu: Any = None
        self._fatal = False
        self._terminated = False
        self._log: collections.deque[str] = collections.deque(maxlen=self.LOG_LINES)
        self.time: float | None = None
        #: keep the instance alive across `free()` for the next run (`instantiate` then resets it)
        self.keep_instance = False

    # -- file checks ------------------------------------------------------------------
    def _read_model_description(self) -> Any:
        from fmpy import read_model_description

        return read_model_description(str(self.fmu))

    def _check_version(self, md: Any) -> None:
        if not str(md.fmiVersion).startswith(self.FMI_VERSION) or md.coSimulation is None:
            raise ValueError(f"instance {self.name}: {self.fmu} is not an FMI {self.FMI_VERSION}.0 "
                             f"Co-Simulation FMU (fmiVersion {md.fmiVersion}, coSimulation "
                             f"{md.coSimulation is not None})")

    @staticmethod
    def _binary_folder() -> str:
        """binaries/<this folder>/ of the FMI version (platform, or platform tuple)."""
        raise NotImplementedError

    def _member(self) -> str:
        from fmpy import sharedLibraryExtension

        ident = self.model_description.coSimulation.modelIdentifier
        return f"binaries/{self._binary_folder()}/{ident}{sharedLibraryExtension}"

    def _check_binary(self) -> None:
        """Refuse an FMU without a binary for this platform before anything runs."""
        member = self._member()
        if self.fmu.is_dir():
            present = (self.fmu / member).is_file()
        else:
            with zipfile.ZipFile(self.fmu) as z:
                present = member in z.namelist()
        if not present:
            raise ValueError(f"instance {self.name}: {self.fmu} has no binary for this platform "
                             f"({member} is missing)")

    # -- parameters -------------------------------------------------------------------
    def _describe_variables(self, md: Any) -> None:
        """Fill `variables` and `feedthrough` from the model description."""
        raise NotImplementedError

    def _check_parameter(self, name: str, value: Any) -> None:
        """Raise ValueError (without the instance name) for a value `name` cannot take."""
        raise NotImplementedError

    def set_parameters(self, parameters: Mapping[str, Any]) -> None:
        """The start values `instantiate()` / `reset()` set, each checked now (naming the
        instance and the variable) so a bad one fails before anything runs."""
        for pname, value in parameters.items():
            try:
                self._check_parameter(pname, value)
            except ValueError as e:
                raise ValueError(f"instance {self.name}: {e}") from None
        self.parameters = dict(parameters)

    # -- log --------------------------------------------------------------------------
    def _log_message(self, status: int, message: bytes | None) -> None:
        """Keep one message of the FMU's logger (called from C: never raises)."""
        try:
            text = message.decode("utf-8", "replace") if message else ""
            self._log.append(f"[{self.STATUS_NAMES.get(status, status)}] {text}")
        except Exception:  # never let a logging problem cross the C boundary
            pass

    def _log_tail(self) -> str:
        return "; FMU log: " + " | ".join(self._log) if self._log else ""

    # -- errors -----------------------------------------------------------------------
    def _fail(self, call: str, status: int | None, detail: str = "") -> SlaveError:
        """The SlaveError of a failed FMI call: the call, its status by name (the
        FMI version's STATUS_NAMES), the detail and what the FMU logged."""
        self._fatal = self._fatal or status == FATAL
        msg = call
        if status is not None:
            msg += f" returned {self.STATUS_NAMES.get(status, status)}"
        if detail:
            msg += f" ({detail})"
        return SlaveError(self.name, self.time, msg + self._log_tail())

    def _call(self, call: str, fn: Callable[[], Any]) -> Any:
        """fn() (an fmpy call); its FMICallException or any error -> `_fail`."""
        from fmpy.fmi1 import FMICallException

        try:
            return fn()
        except FMICallException as e:
            raise self._fail(call, e.status) from None
        except SlaveError:
            raise
        except Exception as e:
            raise self._fail(call, None, str(e)) from None

    def _var(self, name: str):
        try:
            return self.variables[name]
        except KeyError:
            raise ValueError(f"instance {self.name}: {self.fmu.name} has no variable {name!r}") from None

    # -- lifecycle --------------------------------------------------------------------
    def _unzip(self) -> Path:
        co = self.model_description.coSimulation
        return _Extracted.get(self.fmu, private=bool(getattr(co, "canBeInstantiatedOnlyOncePerProcess", False)))

    def _new_instance(self, unzip: Path) -> None:
        """Create the fmpy slave (`_fmu`), call its instantiate and bind the C functions."""
        raise NotImplementedError

    def instantiate(self) -> None:
        """A new instance with the parameters set; a kept one is `reset` instead."""
        if self._fmu is not None and self.keep_instance:
            self.reset()
            return
        self._fatal = self._terminated = False
        self._closed = False
        self._new_instance(self._unzip())
        if self.parameters:
            self.set(self.parameters)

    def _reset_values(self) -> None:
        """What the slave caches of the instance's values goes back to the start values."""

    def reset(self) -> None:
        """fmi2Reset / fmi3Reset, then the parameters, as after `instantiate()`."""
        if self._fmu is None:
            raise SlaveError(self.name, self.time, "reset before instantiate (or after free)")
        if self._fatal:
            raise SlaveError(self.name, self.time, f"cannot reset after {self.CALL_PREFIX}Fatal")
        self._log.clear()
        self._call(f"{self.CALL_PREFIX}Reset", self._fmu.reset)
        self.time = None
        self._terminated = False
        self._closed = False
        self._reset_values()
        if self.parameters:
            self.set(self.parameters)

    def terminate(self) -> None:
        """fmiXTerminate, once; nothing after a Fatal."""
        if self._fmu is not None and not self._fatal and not self._terminated:
            self._terminated = True
            self._call(f"{self.CALL_PREFIX}Terminate", self._fmu.terminate)

    def free(self) -> None:
        """fmiXFreeInstance, once (a kept instance stays for its next run: `release`)."""
        if self.keep_instance and self._fmu is not None and not self._fatal:
            return
        self.release()

    def close(self) -> None:
        """Terminate and free for good (a kept instance too); a second call does nothing."""
        self.keep_instance = False
        super().close()

    def release(self) -> None:
        """Free the instance, kept or not; a second call does nothing."""
        self.keep_instance = False
        if self._fmu is not None:
            fmu, self._fmu = self._fmu, None
            # FMI 2.0 (2.1.3) and 3.0: after Fatal no function of the instance may be
            # called, FreeInstance included; the instance is abandoned.
            if not self._fatal:
                try:
                    fmu.freeInstance()
                except Exception:
                    pass
            self._after_free()

    def _after_free(self) -> None:
        """Hook: drop what the instance registered (the FMI 2.0 logger sink)."""
