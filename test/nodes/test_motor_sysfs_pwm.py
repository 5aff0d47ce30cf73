"""The motor's sysfs_pwm backend on a folder laid out as the kernel's /sys/class/pwm/pwmchipN."""

import threading

import pytest
from nodes.test_motor_driver import _states
from rclpy.parameter import Parameter

from vibes_ros.nodes.motor_driver import MotorDriverError, MotorDriverNode, SysfsPwmBackend

pytestmark = pytest.mark.ros

ATTRIBUTES = ('period', 'duty_cycle', 'enable')


class PwmChip:
    """A pwmchip folder: ``export`` and, once a channel is exported, ``pwmN/`` with attributes.

    A thread plays the kernel's part: writing N to ``export`` creates ``pwmN/``.
    """

    def __init__(self, folder, exported=()):
        self.path = folder / 'pwmchip0'
        self.path.mkdir()
        (self.path / 'export').write_text('')
        for channel in exported:
            self._create(channel)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._kernel, daemon=True)
        self._thread.start()

    def _create(self, channel):
        # built aside and renamed into place: the channel appears whole, as the kernel's does
        building = self.path / f'.pwm{channel}'
        building.mkdir()
        for name in ATTRIBUTES:
            (building / name).write_text('0\n')
        building.rename(self.path / f'pwm{channel}')

    def _kernel(self):
        while not self._stop.wait(0.005):
            text = (self.path / 'export').read_text().strip()
            if text:
                self._create(int(text))
                (self.path / 'export').write_text('')

    def read(self, channel):
        """Return {attribute: int} of channel ``channel``."""
        folder = self.path / f'pwm{channel}'
        values = {}
        for name in ATTRIBUTES:
            text = ''
            while not text:    # a plain file is empty for a moment while it is rewritten
                text = (folder / name).read_text()
            values[name] = int(text)
        return values

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2.0)


@pytest.fixture
def chip(tmp_path):
    chip = PwmChip(tmp_path)
    yield chip
    chip.close()


def test_backend_exports_the_channel_and_writes_the_duty_cycle_of_each_voltage(chip):
    backend = SysfsPwmBackend(chip.path, 2, 40_000, 5.0)
    assert chip.read(2) == {'period': 40_000, 'duty_cycle': 0, 'enable': 1}
    for volts, duty in ((2.0, 16_000), (5.0, 40_000), (0.0, 0), (1.234, 9_872), (7.5, 40_000),
                        (-1.0, 0)):
        backend.apply(volts)
        assert chip.read(2)['duty_cycle'] == duty, volts
    backend.close()
    assert chip.read(2) == {'period': 40_000, 'duty_cycle': 0, 'enable': 0}


def test_an_exported_channel_gets_its_duty_cycle_cleared_before_its_period(chip, monkeypatch):
    # the kernel refuses a period below the duty cycle an earlier user left
    chip._create(0)
    (chip.path / 'pwm0' / 'duty_cycle').write_text('90000\n')
    written = []
    write = SysfsPwmBackend._write
    monkeypatch.setattr(SysfsPwmBackend, '_write', staticmethod(
        lambda path, value: (written.append(path.name), write(path, value))))
    SysfsPwmBackend(chip.path, 0, 50_000, 5.0)
    assert written == ['duty_cycle', 'period', 'enable']
    assert chip.read(0) == {'period': 50_000, 'duty_cycle': 0, 'enable': 1}


def test_missing_chip_or_channel_is_a_clear_error(tmp_path, chip, monkeypatch):
    with pytest.raises(MotorDriverError, match='does not exist'):
        SysfsPwmBackend(tmp_path / 'pwmchip9', 0, 50_000, 5.0)
    chip.close()  # no kernel: the export never creates the channel
    monkeypatch.setattr(SysfsPwmBackend, 'EXPORT_TIMEOUT_S', 0.1)
    with pytest.raises(MotorDriverError, match='pwm3 did not appear'):
        SysfsPwmBackend(chip.path, 3, 50_000, 5.0)


def test_node_drives_the_channel_at_start_on_live_changes_and_at_stop(ros, chip):
    _, states = _states(ros)
    motor = ros.add(MotorDriverNode, backend='sysfs_pwm', pwm_chip=str(chip.path),
                    pwm_channel=1, pwm_period_ns=40_000, supply_voltage=5.0, voltage=2.0,
                    max_voltage=3.0, state_rate_hz=100.0)
    ros.wait_for(lambda: chip.read(1) == {'period': 40_000, 'duty_cycle': 16_000, 'enable': 1},
                 5, '2 V on the channel')
    motor.set_parameters([Parameter('voltage', value=2.5)])
    ros.wait_for(lambda: chip.read(1)['duty_cycle'] == 20_000, 5, '2.5 V on the channel')
    motor.set_parameters([Parameter('enable', value=False)])
    ros.wait_for(lambda: chip.read(1)['duty_cycle'] == 0, 5, 'the motor switched off')
    motor.set_parameters([Parameter('enable', value=True)])
    ros.wait_for(lambda: chip.read(1)['duty_cycle'] == 20_000, 5, 'the motor on again')
    ros.wait_for(lambda: states and states[-1]['voltage_v'] == 2.5, 5, 'the state at 2.5 V')
    ros.remove(motor)
    assert chip.read(1) == {'period': 40_000, 'duty_cycle': 0, 'enable': 0}


def test_a_failed_write_is_counted_and_logged_and_the_node_goes_on(ros, chip):
    _, states = _states(ros)
    motor = ros.add(MotorDriverNode, backend='sysfs_pwm', pwm_chip=str(chip.path),
                    pwm_period_ns=50_000, supply_voltage=5.0, voltage=1.0, state_rate_hz=100.0)
    ros.wait_for(lambda: chip.read(0)['duty_cycle'] == 10_000, 5, '1 V on the channel')
    duty = chip.path / 'pwm0' / 'duty_cycle'
    duty.unlink()
    duty.mkdir()                       # every write to it now fails (also as root)
    motor.set_parameters([Parameter('voltage', value=2.0)])
    ros.wait_for(lambda: motor.backend_failures >= 3, 5, 'failed writes counted')
    # the state reports the voltage that last reached the motor, not the one asked for
    assert states[-1]['voltage_v'] == 1.0 and motor.applied_voltage == 1.0
    duty.rmdir()
    duty.write_text('10000\n')
    ros.wait_for(lambda: chip.read(0)['duty_cycle'] == 20_000, 5, 'the retried write')
    ros.wait_for(lambda: states[-1]['voltage_v'] == 2.0, 5, 'the state at 2 V')
    failures = motor.backend_failures
    ros.remove(motor)
    assert motor.backend_failures == failures
    assert chip.read(0) == {'period': 50_000, 'duty_cycle': 0, 'enable': 0}
